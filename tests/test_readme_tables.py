"""The README's generated sections match the code: the observation table between the
``observation-table`` markers is ``markdown_table`` of the default layout
(``python scripts/gen_readme_tables.py`` rewrites it)."""

import importlib.util
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _script():
    spec = importlib.util.spec_from_file_location("gen_readme_tables", os.path.join(ROOT, "scripts", "gen_readme_tables.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_readme_observation_table_is_the_generated_one():
    gen = _script()
    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as f:
        text = f.read()
    assert gen.rewrite(text) == text, "README observation table is stale: run python scripts/gen_readme_tables.py"
    assert gen.main(["--check"]) == 0


def test_generated_table_lists_every_block_of_the_default_layout():
    from swarmcover.coverage_v0 import parallel_env

    table = _script().observation_section()
    layout = parallel_env(n_drones=3).observation_layout()
    lines = table.splitlines()
    assert len(lines) == 2 + len(layout)
    for (name, a, b, _), line in zip(layout, lines[2:]):
        assert line.startswith(f"| {a if b - a == 1 else f'{a}–{b - 1}'} | `{name}` |")
    assert "162" in lines[-1]  # the default layout ends at index 162 (163 values)


def test_a_stale_table_is_detected():
    gen = _script()
    stale = f"intro\n{gen.BEGIN}\n| old |\n{gen.END}\noutro\n"
    new = gen.rewrite(stale)
    assert new != stale and "| old |" not in new and new.startswith("intro\n") and new.endswith("outro\n")
    assert gen.rewrite(new) == new
