"""The batch of other builds of the engine against this checkout's, all in one process.

    python benchmarks/engine_ab.py --commit old=5452f13                  # this checkout vs a commit
    python benchmarks/engine_ab.py --variant v3="-C target-cpu=x86-64-v3" --pgo
    python benchmarks/engine_ab.py --commit old=HEAD~3 --m 64 256 --turns 30

Every variant is a build of the binding (``cargo build --release -p swarmcover-python``) in its
own target directory under ``target/engine-ab/``:

* ``default``: this checkout, working tree as it is, with the flags of ``.cargo/config.toml``
  (``-C target-cpu=x86-64-v2``);
* ``--commit NAME=REV``: the tree of commit REV (``git archive``), same flags;
* ``--variant NAME=FLAGS``: this checkout with FLAGS after the default ones (a later
  ``-C target-cpu`` wins);
* ``--pgo``: this checkout, profile-guided. An instrumented build (``-C profile-generate``)
  steps batches of M = 64, 256 and 1024 in a child process, ``llvm-profdata`` (the Rust
  toolchain's ``llvm-tools`` component: ``rustup component add llvm-tools``) merges the profile,
  and the variant is built with ``-C profile-use``. Skipped, saying why, without the tool.

All builds are loaded into this process, each as its own copy of the extension, so they share
the machine's state (on a shared host the speed of one binary drifts by ±30 % between minutes,
which no comparison of separate runs survives). At each M every variant builds a batch of the
default config (N = 3, same seed; one thread below M = 1024, two from it), and they step in turns
of ``--block`` steps, in alternating order, with the same random actions. Printed per M: each
variant's speed over the default build's, and whether its observations and rewards stayed bit
for bit the default build's. A build that cannot run the current default config (an older
engine that rejects a newer field) is reported and left out.

Each build takes a few minutes; later runs reuse them (cargo rebuilds what changed). At
M = 4096 each batch holds ~3 GB.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import shutil
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
from vector_throughput import _pool

ROOT = Path(__file__).resolve().parent.parent
WORK = ROOT / "target" / "engine-ab"


def checkout_rustflags() -> str:
    """The rustflags `.cargo/config.toml` gives this machine's architecture: RUSTFLAGS replaces
    them, so every build passes them on."""
    targets = tomllib.loads((ROOT / ".cargo" / "config.toml").read_text()).get("target", {})
    return " ".join(f for key, table in targets.items() if platform.machine() in key for f in table.get("rustflags", []))


BASE_FLAGS = checkout_rustflags()
TRAIN = """
import importlib.util, sys, numpy as np
spec = importlib.util.spec_from_file_location("pgo_train._engine", sys.argv[1])
mod = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mod)
cfg = sys.argv[2]
rng = np.random.default_rng(0)
for m, steps in ((64, 400), (256, 100), (1024, 30)):
    b = mod.BatchWorld(cfg, m, 1)
    b.reset(0)
    for k in range(steps):
        b.step(rng.uniform(-1, 1, (m, 3, 3)).astype(np.float32))
"""


def build(name: str, src: Path, rustflags: str) -> Path:
    """Builds the binding of the tree `src` with `rustflags`; returns its shared object (one
    path per variant, so each loads as its own copy)."""
    target = WORK / name
    env = dict(os.environ, RUSTFLAGS=rustflags, CARGO_TARGET_DIR=str(target))
    print(f"== building {name}: {src} RUSTFLAGS={rustflags!r}", flush=True)
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "swarmcover-python"], cwd=src, env=env, check=True)
    return target / "release" / "lib_engine.so"


def commit_tree(name: str, rev: str) -> Path:
    """The tree of commit `rev`, unpacked under target/engine-ab/src/NAME (kept while it is
    the same commit, so cargo's build stays current)."""
    found = subprocess.run(["git", "rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}"], cwd=ROOT, capture_output=True, text=True)
    if found.returncode != 0:
        raise ValueError(f"--commit {name}={rev}: not a commit of this repository")
    sha = found.stdout.strip()
    src = WORK / "src" / name
    stamp = src / ".engine-ab-commit"
    if not (stamp.exists() and stamp.read_text() == sha):
        shutil.rmtree(src, ignore_errors=True)
        src.mkdir(parents=True)
        archive = subprocess.run(["git", "archive", sha], cwd=ROOT, capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
        stamp.write_text(sha)
    print(f"== {name} = {rev} ({sha[:10]})")
    return src


def llvm_profdata() -> Path | None:
    sysroot = subprocess.run(["rustc", "--print", "sysroot"], capture_output=True, text=True, check=True).stdout.strip()
    vv = subprocess.run(["rustc", "-vV"], capture_output=True, text=True, check=True).stdout.splitlines()
    host = next(line.split()[1] for line in vv if line.startswith("host:"))
    tool = Path(sysroot) / "lib" / "rustlib" / host / "bin" / "llvm-profdata"
    return tool if tool.exists() else None


def build_pgo(cfg: str) -> Path | None:
    tool = llvm_profdata()
    if tool is None:
        print("!! pgo skipped: the toolchain has no llvm-profdata (rustup component add llvm-tools)")
        return None
    prof = WORK / "pgo-profile"
    shutil.rmtree(prof, ignore_errors=True)
    prof.mkdir(parents=True)
    gen = build("pgo-generate", ROOT, f"{BASE_FLAGS} -C profile-generate={prof}")
    # The profile is written when the instrumented process exits.
    subprocess.run([sys.executable, "-c", TRAIN, str(gen), cfg], check=True)
    merged = prof / "merged.profdata"
    subprocess.run([str(tool), "merge", "-o", str(merged), *map(str, prof.glob("*.profraw"))], check=True)
    return build("pgo", ROOT, f"{BASE_FLAGS} -C profile-use={merged}")


def load(name: str, path: Path):
    # The module's init symbol follows the last part of its name, so each copy loads as
    # `<variant>._engine` beside the others.
    spec = importlib.util.spec_from_file_location(f"engine_ab_{name.replace('-', '_')}._engine", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def digest(b) -> bytes:
    return np.asarray(b.obs).tobytes() + np.asarray(b.reward).tobytes()


def batches_for(mods: dict, cfg: str, m: int, threads: int) -> dict:
    out = {}
    for name, mod in mods.items():
        try:
            out[name] = mod.BatchWorld(cfg, m, threads)
        except Exception as e:  # an older engine's own error for a config it does not know
            if name == "default":
                raise
            print(f"!! {name} left out at M={m}: {type(e).__name__}: {e}")
            continue
        out[name].reset(0)
    return out


def compare(mods: dict, cfg: str, m: int, turns: int, block: int) -> None:
    pool = _pool((m, 3, 3), seed=1)
    threads = 2 if m >= 1024 else 1
    batches = batches_for(mods, cfg, m, threads)
    spent = dict.fromkeys(batches, 0.0)
    same = dict.fromkeys(batches, True)
    k = 0
    for turn in range(turns):
        order = list(batches) if turn % 2 == 0 else list(reversed(batches))
        for name in order:
            b = batches[name]
            t0 = time.perf_counter()
            for s in range(block):
                b.step(pool[(k + s) % 16])
            spent[name] += time.perf_counter() - t0
        k += block
        ref = digest(batches["default"])
        for name, b in batches.items():
            same[name] &= digest(b) == ref
    base = spent["default"]
    per = turns * block * m * 3
    rows = [f"{name} {base / t:.3f}x ({t * 1e9 / per:.0f} ns){'' if same[name] else ' OUTPUTS DIFFER'}" for name, t in spent.items() if name != "default"]
    print(f"M={m:5d} threads={threads}: default {base * 1e9 / per:.0f} ns per agent-step;  " + "  ".join(rows), flush=True)


def named(ap: argparse.ArgumentParser, option: str, value: str, taken: set) -> tuple[str, str]:
    name, _, rest = value.partition("=")
    if not name or not rest or name in taken or name in ("default", "pgo", "pgo-generate", "src", "pgo-profile"):
        ap.error(f"{option} {value!r}: want a new NAME=VALUE")
    taken.add(name)
    return name, rest


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--commit", action="append", default=[], metavar="NAME=REV", help="a build of commit REV (repeatable)")
    ap.add_argument("--variant", action="append", default=[], metavar="NAME=FLAGS", help="a build of this checkout with these RUSTFLAGS after the default ones (repeatable)")
    ap.add_argument("--pgo", action="store_true", help="a profile-guided build of this checkout")
    ap.add_argument("--m", type=int, nargs="+", default=[64, 1024, 4096])
    ap.add_argument("--turns", type=int, default=20)
    ap.add_argument("--block", type=int, default=0, help="steps per turn (default: ~12k agent-steps)")
    args = ap.parse_args(argv)
    if not (args.commit or args.variant or args.pgo):
        ap.error("nothing to compare: give --commit, --variant or --pgo")
    if min(args.m) < 1 or args.turns < 1 or args.block < 0:
        ap.error("--m and --turns must be at least 1, --block at least 0")

    from swarmcover.config import resolve_config

    # Every name and commit checked before the first build (each takes minutes).
    taken: set = set()
    trees = {}
    for c in args.commit:
        name, rev = named(ap, "--commit", c, taken)
        try:
            trees[name] = commit_tree(name, rev)
        except ValueError as e:
            ap.error(str(e))
    flags = dict(named(ap, "--variant", v, taken) for v in args.variant)
    cfg = resolve_config(None, n_drones=3)
    paths = {"default": build("default", ROOT, BASE_FLAGS)}
    paths.update({name: build(name, src, BASE_FLAGS) for name, src in trees.items()})
    paths.update({name: build(name, ROOT, f"{BASE_FLAGS} {f}") for name, f in flags.items()})
    if args.pgo and (p := build_pgo(cfg)) is not None:
        paths["pgo"] = p
    mods = {name: load(name, p) for name, p in paths.items()}
    print(f"# engine_ab  N=3  default config  cpus={os.cpu_count()}  turns={args.turns}")
    for m in args.m:
        compare(mods, cfg, m, args.turns, args.block or max(2, 4096 // m))
    return 0


if __name__ == "__main__":
    sys.exit(main())
