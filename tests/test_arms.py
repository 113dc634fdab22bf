"""Published arm files as they come (issue 22): tool sites, random scenarios, the arm files' refusals."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import fttestbed as ft
from fttestbed.errors import InputError, RobotError
from fttestbed.kinematics.robot import MSG_NO_SITE
from fttestbed.scenario.random import random_scenario

MENAGERIE = Path(__file__).parent / "data" / "menagerie"


def test_panda_with_hand_refused_naming_sites_and_the_fix():
    """The Panda-with-hand file has no site: a one-line error that lists the sites (none) and says to add one."""
    with pytest.raises(RobotError) as err:
        ft.load_robot(str(MENAGERIE / "panda.xml"), tool_site="hand")
    msg = str(err.value)
    assert msg == MSG_NO_SITE.format(name="panda", site="hand", sites="none")
    assert "\n" not in msg and "sites: none" in msg and '<site name="hand"/>' in msg


def test_random_scenario_keeps_tool_site_and_limit_mode(tmp_path):
    """A path + tool_site: the scenario names the site, writes the robot's own limit mode
    ("model" on the Gen3, whose joints 1, 3, 5, 7 are continuous) and loads back the same robot."""
    s = random_scenario(3, str(MENAGERIE / "gen3.xml"), tool_site="pinch_site")
    assert s.robot.tool_site == "pinch_site"
    d = tomllib.loads(s.to_toml())
    assert d["robot"]["tool_site"] == "pinch_site"
    assert d["joint_limits"] == "model"
    f = tmp_path / "g.toml"
    f.write_text(s.to_toml())
    back = ft.load_scenario(f)
    assert back.robot.tool_site == "pinch_site"
    assert (back.robot.enforced == s.robot.enforced).all()
    assert not back.robot.enforced[[0, 2, 4, 6]].any()


def test_random_scenario_tool_site_conflict_with_robot():
    rob = ft.load_robot(str(MENAGERIE / "gen3.xml"), tool_site="pinch_site")
    assert random_scenario(3, rob).robot.tool_site == "pinch_site"
    with pytest.raises(InputError, match="tool_site 'tool' differs from the robot's 'pinch_site'"):
        random_scenario(3, rob, tool_site="tool")


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fttestbed", *args], capture_output=True, text=True, timeout=300)


def test_cli_scenario_random_tool_site(tmp_path):
    out = tmp_path / "s.toml"
    r = _cli("scenario", "random", "--seed", "4", "--robot", str(MENAGERIE / "gen3.xml"),
             "--tool-site", "pinch_site", "-o", str(out))
    assert r.returncode == 0, r.stderr
    d = tomllib.loads(out.read_text())
    assert d["robot"]["tool_site"] == "pinch_site" and d["joint_limits"] == "model"
    c = _cli("scenario", "check", str(out))
    assert c.returncode == 0 and f"{out}: ok" in c.stdout
    bad = _cli("scenario", "random", "--seed", "4", "--robot", str(MENAGERIE / "gen3.xml"))
    assert bad.returncode == 2
    assert "no site named 'tool'" in bad.stderr and "'pinch_site'" in bad.stderr
