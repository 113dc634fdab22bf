"""docs/scenario_format.md stays true: each table lists exactly the keys the loader accepts,
in the loader's order, with the loader's defaults, and the bundled robots and tasks."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from fttestbed.kinematics.robot import ROBOTS, TASKS, TOOL_SITE
from fttestbed.planning.options import PlannerOptions
from fttestbed.scenario import format as S
from fttestbed.scenario.obstacles import RANDOM_DEFAULTS, RANDOM_MAX_COUNT
from fttestbed.scenario.toml import toml_value

DOC = Path(__file__).resolve().parent.parent / "docs" / "scenario_format.md"


def _tables() -> dict[str, list[list[str]]]:
    """Section title -> rows (cells without the backticks) of its key table."""
    out: dict[str, list[list[str]]] = {}
    section = None
    for line in DOC.read_text().splitlines():
        if line.startswith("## "):
            section = line[3:].strip()
        elif section and line.startswith("| `"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            out.setdefault(section, []).append(cells)
    return out


TABLES = _tables()
SECTIONS = {
    "Top level": S.TOP_KEYS,
    "[robot]": S.ROBOT_KEYS,
    "[start] and [goal]": S.POSE_KEYS,
    "[[obstacles]]": S.OBSTACLE_KEYS,
    "[obstacles_random]": S.RANDOM_KEYS,
    "[planner]": PlannerOptions.keys(),
}


def _key(cells: list[str]) -> str:
    return cells[0].strip("`")


@pytest.mark.parametrize("section", sorted(SECTIONS))
def test_doc_lists_exactly_the_accepted_keys(section):
    assert [_key(c) for c in TABLES[section]] == list(SECTIONS[section])


def test_doc_has_no_other_key_tables():
    assert set(TABLES) == set(SECTIONS)


def test_planner_and_random_defaults_are_the_code_defaults():
    defaults = PlannerOptions().to_dict()
    for cells in TABLES["[planner]"]:
        assert cells[2] == f"`{toml_value(defaults[_key(cells)])}`", cells
    for cells in TABLES["[obstacles_random]"]:
        assert cells[2] == f"`{toml_value(RANDOM_DEFAULTS[_key(cells)])}`", cells
    count = next(c for c in TABLES["[obstacles_random]"] if _key(c) == "count")
    assert count[4] == f"0 to {RANDOM_MAX_COUNT}"


def test_robots_tasks_and_tool_site_are_the_code_ones():
    rows = {_key(c): c for c in TABLES["Top level"] + TABLES["[robot]"]}
    names = ", ".join(f"`{n}`" for n in ROBOTS)
    assert names in rows["robot"][4] and names in rows["name"][4]
    assert re.findall(r'`"(\w+)"`', rows["task"][4]) == list(TASKS)
    assert rows["tool_site"][2] == f'`"{TOOL_SITE}"`'
    assert rows["joint_limits"][2] == '`"model"`' and rows["self_collision"][2] == rows["floor"][2] == "`false`"


def test_format_module_and_readme_point_to_the_doc():
    assert "docs/scenario_format.md" in (S.__doc__ or "")
    assert "docs/scenario_format.md" in (DOC.parent.parent / "README.md").read_text()
