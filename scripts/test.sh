#!/usr/bin/env bash
# The project's test command: Rust unit/property/doc tests, then the Python test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --workspace --release
python -m pytest -q -rs tests
