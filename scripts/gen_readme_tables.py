"""Rewrites the generated tables of README.md from the code.

The observation table (between ``<!-- observation-table:begin -->`` and
``<!-- observation-table:end -->``) is ``swarmcover.coverage_v0.markdown_table`` of the default
config's observation layout. ``python scripts/gen_readme_tables.py`` rewrites it in place;
``--check`` only reports (exit 1) when the README differs. tests/test_readme_tables.py runs the
check.
"""

from __future__ import annotations

import argparse
import os
import sys

README = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "README.md")
BEGIN, END = "<!-- observation-table:begin -->", "<!-- observation-table:end -->"


def observation_section() -> str:
    """The Markdown between the markers: the default layout's table."""
    from swarmcover._engine import World
    from swarmcover.config import resolve_config
    from swarmcover.coverage_v0 import markdown_table

    return markdown_table(World(resolve_config()).observation_layout())


def rewrite(text: str) -> str:
    """``text`` with the section between the markers replaced by the generated table."""
    start, stop = text.find(BEGIN), text.find(END)
    if start < 0 or stop < start:
        raise ValueError(f"README lacks the markers {BEGIN} … {END}")
    return text[: start + len(BEGIN)] + "\n" + observation_section() + "\n" + text[stop:]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="do not write; exit 1 if README.md is out of date")
    args = p.parse_args(argv)
    with open(README, encoding="utf-8") as f:
        text = f.read()
    new = rewrite(text)
    if args.check:
        if new != text:
            print("README.md: the observation table is out of date; run python scripts/gen_readme_tables.py", file=sys.stderr)
            return 1
        return 0
    if new != text:
        with open(README, "w", encoding="utf-8") as f:
            f.write(new)
        print("README.md: observation table rewritten")
    return 0


if __name__ == "__main__":
    sys.exit(main())
