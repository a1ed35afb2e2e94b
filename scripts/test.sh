#!/usr/bin/env bash
# The project's test command: Rust unit/property/doc tests, then the Python test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --workspace --release
# The batch bench's phase switches (feature `phase-switches`, never in a build users get): each
# leaves out only its phase, and the `--phases` table's two batches stay equal with none left out.
cargo test --release -p swarmcover --features phase-switches --test phase_switches
cargo bench -p swarmcover --features phase-switches --bench batch_step -- --phases-quick
# The thread-scaling table runs (one batch on one and two threads, two half batches at once).
cargo bench -p swarmcover --features phase-switches --bench batch_step -- --thread-scaling-quick
python -m pytest -q -rs tests
