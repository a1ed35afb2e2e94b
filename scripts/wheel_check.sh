#!/usr/bin/env bash
# Builds the swarmcover wheel and proves that it installs and runs on a machine without Rust:
#   1. maturin build --release -o DIR/dist  (one abi3 wheel for CPython >= 3.11)
#   2. checks that the wheel ships the type stubs and the py.typed marker
#   3. a clean virtual environment, the wheel installed there with cargo/rustc removed from PATH
#      (dependencies as binary wheels only, so nothing can be compiled on the way)
#   4. imports swarmcover from that environment and steps an env.
#
# Usage: bash scripts/wheel_check.sh [DIR]   (DIR: where the wheel and the venv go; default: a
# temporary directory, removed at the end). PYTHON picks the interpreter (default: python3).
set -euo pipefail
cd "$(dirname "$0")/.."
REPO="$PWD"
PYTHON="${PYTHON:-python3}"

if [[ $# -ge 1 ]]; then
    WORK="$(mkdir -p "$1" && cd "$1" && pwd)"
else
    WORK="$(mktemp -d)"
    trap 'rm -rf "$WORK"' EXIT
fi

# A PATH without any directory holding cargo or rustc.
path_without_rust() {
    local dir out=""
    local -a dirs
    IFS=: read -ra dirs <<< "$PATH"
    for dir in "${dirs[@]}"; do
        [[ -z "$dir" || -e "$dir/cargo" || -e "$dir/rustc" ]] && continue
        out="${out:+$out:}$dir"
    done
    printf '%s' "$out"
}

echo "== build: maturin build --release -o $WORK/dist"
MATURIN=(maturin)
if ! command -v maturin >/dev/null 2>&1; then
    "$PYTHON" -m venv "$WORK/build-venv"
    "$WORK/build-venv/bin/python" -m pip install -q "maturin>=1.9.4,<2"
    MATURIN=("$WORK/build-venv/bin/maturin")
fi
rm -rf "$WORK/dist"
"${MATURIN[@]}" build --release -i "$PYTHON" -o "$WORK/dist"
shopt -s nullglob
wheels=("$WORK"/dist/swarmcover-*.whl)
[[ ${#wheels[@]} -eq 1 ]] || { echo "expected one wheel in $WORK/dist, found ${#wheels[@]}" >&2; exit 1; }
WHEEL="${wheels[0]}"
echo "wheel: $(basename "$WHEEL")"

echo "== contents: stubs and py.typed"
"$PYTHON" - "$WHEEL" <<'EOF'
import sys, zipfile
names = set(zipfile.ZipFile(sys.argv[1]).namelist())
need = ["swarmcover/py.typed", "swarmcover/_engine.pyi"]
missing = [n for n in need if n not in names]
if missing:
    sys.exit(f"the wheel lacks {missing}")
if not any(n.startswith("swarmcover/_engine.") and n.endswith((".so", ".pyd")) for n in names):
    sys.exit("the wheel has no compiled swarmcover._engine")
print("ok:", ", ".join(need), "and the compiled extension")
EOF

echo "== install into a clean venv, no Rust on PATH"
rm -rf "$WORK/venv"
"$PYTHON" -m venv "$WORK/venv"
NO_RUST_PATH="$WORK/venv/bin:$(path_without_rust)"
cd "$WORK"  # away from the source tree, so only the installed package can be imported
env PATH="$NO_RUST_PATH" bash -c '! command -v cargo && ! command -v rustc' >/dev/null \
    || { echo "cargo or rustc still on the stripped PATH" >&2; exit 1; }
env PATH="$NO_RUST_PATH" python -m pip install -q --disable-pip-version-check --only-binary=:all: "$WHEEL"

echo "== import and step"
env PATH="$NO_RUST_PATH" python -c '
import swarmcover
env = swarmcover.coverage_v0.parallel_env(n_drones=3, raster_cell_m=0.5)
obs, _ = env.reset(seed=0)
obs, rewards, *_ = env.step({a: env.action_space(a).sample() for a in env.agents})
print("ok:", swarmcover.__file__, "stepped", len(obs), "drones, reward", rewards["drone_0"])
' | tee "$WORK/step.txt"
grep -q "^ok: $WORK/venv/" "$WORK/step.txt" || { echo "swarmcover was not imported from the clean venv" >&2; exit 1; }
echo "wheel check passed (source: $REPO)"
