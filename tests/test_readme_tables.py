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


def test_readme_custom_map_example_builds_and_runs(tmp_path):
    """The "your own map" TOML of the README's Scenarios section is a valid config: it builds,
    steps, and its map has the outline, hole and zones it shows."""
    import re

    import numpy as np

    from swarmcover.coverage_v0 import parallel_env

    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as f:
        section = f.read().split("## Scenarios", 1)[1].split("\n## ", 1)[0]
    (toml_text,) = re.findall(r"```toml\n(.*?)```", section, flags=re.S)
    path = tmp_path / "my_map.toml"
    path.write_text(toml_text)
    env = parallel_env(config=str(path), n_drones=3, max_cycles=5, raster_cell_m=0.5)
    env.reset(seed=0)
    env.step({a: np.zeros(3, np.float32) for a in env.agents})
    geo = env.map_geometry()
    assert len(geo["outline"]) == 6 and len(geo["holes"]) == 1
    assert len(geo["zones"]) == 2 + 3  # two static, three procedural
    assert env.metrics()["zones_placed"] == 3


def test_readme_scenario_table_lists_every_shipped_scenario_and_its_picture():
    from swarmcover import scenarios

    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as f:
        text = f.read()
    for name in scenarios.names():
        assert f"| `{name}` |" in text and f"(docs/scenarios/{name}.png)" in text, name
        assert os.path.isfile(os.path.join(ROOT, "docs", "scenarios", f"{name}.png")), name
