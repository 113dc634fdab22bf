"""Issue #20 items 6-8 and the input/output errors: each reproduced, then refused with one line.

Couplings (<equality> among the arm's joints), incomplete outputs (a full disk: RLIMIT_FSIZE
in a subprocess), a false "unreachable" (IK outside the enforced limits), unbounded reads and
integers, outputs that are inputs, names that leave the output folder, raw warnings.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import fttestbed as ft
from fttestbed.cli.main import main
from fttestbed.io import atomic_write, read_capped, safe_name
from fttestbed.viz.render import mp4_incomplete

ROOT = Path(__file__).resolve().parents[1]
PLANAR = ROOT / "scenarios" / "planar3r_a.toml"
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def run_limited(code: str, fsize: int, cwd: Path) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh Python whose files may not grow past ``fsize`` bytes (a full disk)."""
    pre = f"import resource; resource.setrlimit(resource.RLIMIT_FSIZE, ({fsize}, {fsize}))\n"
    return subprocess.run([sys.executable, "-c", pre + textwrap.dedent(code)], cwd=cwd, env=ENV,
                          capture_output=True, text=True, timeout=300)


def cli(args, capsys) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def one_error_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("fttestbed: error: "), err
    assert "Traceback" not in err
    return lines[0]


# ------------------------------------------------------------------ item 7: incomplete outputs
def test_mp4_on_a_full_disk_is_an_error_and_leaves_no_file(tmp_path):
    out = tmp_path / "v.mp4"
    r = run_limited(f"""
        import sys
        from fttestbed.cli.main import main
        sys.exit(main(["render", {str(PLANAR)!r}, "-o", {str(out)!r}, "--fail-joint", "none"]))
    """, 64 * 1024, tmp_path)
    assert r.returncode == 2, r.stderr
    line = one_error_line(r.stderr)
    assert "incomplete" in line and str(out) in line and ".fttestbed-stage" not in line
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_simulate_video_on_a_full_disk_writes_nothing(tmp_path):
    r = run_limited(f"""
        import sys
        from fttestbed.cli.main import main
        sys.exit(main(["simulate", {str(PLANAR)!r}, "--video", "v.mp4", "--json", "o.json",
                       "--fail-joint", "none"]))
    """, 64 * 1024, tmp_path)
    assert r.returncode == 2, r.stderr
    assert "v.mp4" in one_error_line(r.stderr)
    assert list(tmp_path.iterdir()) == []


def test_atomic_write_on_a_full_disk_raises_and_leaves_no_file(tmp_path):
    r = run_limited("""
        from fttestbed.io import atomic_write
        try:
            atomic_write("big.bin", b"x" * 200_000)
        except OSError as exc:
            print("OSError", exc.filename)
    """, 64 * 1024, tmp_path)
    assert r.stdout.strip() == "OSError big.bin", r.stdout + r.stderr
    assert list(tmp_path.iterdir()) == []


def test_mp4_check_tells_complete_from_truncated(tmp_path):
    good = tmp_path / "good.mp4"
    ft_scene = ft.Scene(ft.load_robot("planar3r"), [])
    q0 = ft_scene.robot.home
    t = np.linspace(0, 0.5, 6)
    q = q0 + np.outer(t, np.ones(3) * 0.2)
    ft.render_trajectory(ft_scene, t, q, good, width=64, height=48)
    assert mp4_incomplete(good) is None
    data = good.read_bytes()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(data[: len(data) // 2])
    assert mp4_incomplete(cut) is not None


# ------------------------------------------------------------------ reads: size cap, regular files
@pytest.mark.parametrize("argv", [
    ["plan", "/dev/zero", "-o", "{tmp}/p.json"],
    ["simulate", str(PLANAR), "--plan", "/dev/zero"],
    ["plot", "/dev/zero", "-o", "{tmp}/f.png"],
    ["scenario", "check", "/dev/zero"],
])
def test_device_inputs_are_refused_in_one_line(argv, tmp_path, capsys):
    code, _, err = cli([a.format(tmp=tmp_path) for a in argv], capsys)
    assert code == 2
    assert "not a regular file" in one_error_line(err)
    assert list(tmp_path.iterdir()) == []


def test_read_capped_refuses_large_and_fifo(tmp_path):
    big = tmp_path / "big"
    big.write_bytes(b"0" * 2048)
    assert read_capped(big, 4096) == b"0" * 2048
    with pytest.raises(OSError, match="too large"):
        read_capped(big, 1024)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(OSError, match="not a regular file"):
        read_capped(fifo)


def test_deeply_nested_plan_json_is_one_line(tmp_path, capsys):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 200_000 + "]" * 200_000)
    code, _, err = cli(["plot", deep, "-o", tmp_path / "f.png"], capsys)
    assert code == 2 and "nested too deeply" in one_error_line(err)


@pytest.mark.parametrize("content", [b"PK\x03\x04garbage", b"garbage", b""])
def test_garbage_trajectory_is_one_line(content, tmp_path, capsys):
    plan_json = tmp_path / "p.json"
    assert cli(["plan", PLANAR, "-o", plan_json], capsys)[0] == 0
    bad = tmp_path / "g.npz"
    bad.write_bytes(content)
    code, _, err = cli(["plot", plan_json, "-o", tmp_path / "f.png", "--trajectory", bad], capsys)
    assert code == 2 and "trajectory" in one_error_line(err)
    assert not (tmp_path / "f.png").exists()


# ------------------------------------------------------------------ security: outputs, names
def test_outputs_that_are_inputs_are_refused(tmp_path, capsys):
    s = tmp_path / "s.toml"
    shutil.copy(PLANAR, s)
    before = s.read_bytes()
    link = tmp_path / "l.toml"
    link.symlink_to(s)
    for argv in (["plan", s, "-o", s], ["simulate", s, "--json", s], ["simulate", s, "--trajectory", link],
                 ["render", s, "-o", tmp_path / "s.mp4", "--plan", tmp_path / "s.mp4"]):
        code, _, err = cli(argv, capsys)
        assert code == 2, argv
        assert "is an input of this command" in one_error_line(err) or "mp4" in err
    assert s.read_bytes() == before


def test_render_suffix_checked_before_any_work(tmp_path, capsys, monkeypatch):
    import fttestbed.cli.sim as sim_cli

    def boom(*a, **k):
        raise AssertionError("loaded the scenario before checking the output suffix")

    monkeypatch.setattr(sim_cli, "load_scenario", boom)
    for argv in (["render", PLANAR, "-o", tmp_path / "v.txt"], ["simulate", PLANAR, "--video", tmp_path / "v.txt"]):
        code, _, err = cli(argv, capsys)
        assert code == 2 and "'" + str(tmp_path / "v.txt") + "'" in one_error_line(err)
        assert "stage" not in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name,expected", [("../../x", "_.._x"), ("a/b", "a_b"), ("..", "scenario"),
                                           ("", "scenario"), (".hidden", "hidden"), ("ok-1.2_x", "ok-1.2_x")])
def test_safe_name_is_one_component(name, expected):
    got = safe_name(name)
    assert got == expected
    assert "/" not in got and not got.startswith(".")


def test_demo_never_writes_outside_its_folder(tmp_path, capsys):
    s = tmp_path / "s.toml"
    s.write_text(PLANAR.read_text().replace('name = "planar3r_a"', 'name = "../../x"'))
    out = tmp_path / "a" / "b"
    code, _, err = cli(["demo", "--scenario", s, "--out", out], capsys)
    assert code == 0, err
    outside = [p for p in tmp_path.rglob("*") if p.is_file() and out not in p.parents and p != s]
    assert outside == []
    assert len(list(out.iterdir())) == 6


# ------------------------------------------------------------------ item 6: couplings
COUPLED = """<mujoco model="coupled">
  <worldbody>
    <body name="link1">
      <joint name="j1" type="hinge" axis="0 0 1"/>
      <geom type="capsule" fromto="0 0 0 0.5 0 0" size="0.02"/>
      <body name="link2" pos="0.5 0 0">
        <joint name="j2" type="hinge" axis="0 0 1"/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.02"/>
        <body name="link3" pos="0.4 0 0">
          <joint name="j3" type="hinge" axis="0 0 1"/>
          <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02"/>
          <site name="tool" pos="0.3 0 0"/>
          <body name="finger_a" pos="0.3 0 0">
            <joint name="fa" type="slide" axis="0 1 0" range="0 0.02"/>
            <geom type="box" size="0.01 0.01 0.01"/>
          </body>
          <body name="finger_b" pos="0.3 0 0">
            <joint name="fb" type="slide" axis="0 -1 0" range="0 0.02"/>
            <geom type="box" size="0.01 0.01 0.01"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <custom><text name="fttestbed.task" data="xy"/></custom>
  {extra}
</mujoco>
"""


@pytest.mark.parametrize("extra,joints", [
    ('<equality><joint name="c12" joint1="j1" joint2="j2"/></equality>', "j1, j2"),
    ('<equality><joint joint1="j3" joint2="fa"/></equality>', "j3"),
    ('<tendon><fixed name="t"><joint joint="j1" coef="1"/><joint joint="j2" coef="-1"/></fixed></tendon>'
     '<equality><tendon name="ct" tendon1="t"/></equality>', "j1, j2"),
    ('<equality><weld name="w" body1="link3"/></equality>', "j1, j2, j3"),
    ('<equality><connect name="cn" body1="link2" body2="link3" anchor="0 0 0"/></equality>', "j3"),
    ('<equality><weld body1="finger_a" body2="link1"/></equality>', "j2, j3"),
])
def test_couplings_among_arm_joints_are_refused(extra, joints, tmp_path):
    f = tmp_path / "coupled.xml"
    f.write_text(COUPLED.format(extra=extra))
    with pytest.raises(ft.RobotError) as err:
        ft.load_robot(f)
    msg = str(err.value)
    assert "\n" not in msg and "couples the arm's joints" in msg and f"({joints})" in msg


@pytest.mark.parametrize("extra", [
    "",
    '<equality><joint name="fingers" joint1="fa" joint2="fb"/></equality>',
    '<equality><weld body1="finger_a" body2="finger_b"/></equality>',
    '<equality><joint joint1="j1" joint2="j2" active="false"/></equality>',
    '<tendon><fixed name="t"><joint joint="fa" coef="1"/><joint joint="fb" coef="1"/></fixed></tendon>'
    '<equality><tendon tendon1="t"/></equality>',
])
def test_couplings_off_the_arm_are_allowed(extra, tmp_path):
    f = tmp_path / "fingers.xml"
    f.write_text(COUPLED.format(extra=extra))
    robot = ft.load_robot(f)  # the fingers are off the chain to the tool: held, not planned (issue 22)
    assert robot.dof == 3 and robot.held.names == ("fa", "fb")


def test_menagerie_finger_couplings_are_not_refused(tmp_path):
    data = ROOT / "tests" / "data" / "menagerie"
    robot = ft.load_robot(data / "xarm7.xml", tool_site="link_tcp")
    assert robot.dof == 7 and len(robot.held.names) == 6  # the gripper's six hinges are held
    panda = (data / "panda.xml").read_text().replace(
        '<body name="hand" quat="0.9238795 0 0 -0.3826834">',
        '<body name="hand" quat="0.9238795 0 0 -0.3826834"><site name="tool" pos="0 0 0.1"/>', 1)
    (tmp_path / "panda.xml").write_text(panda)
    hand = ft.load_robot(tmp_path / "panda.xml")
    assert hand.dof == 7 and hand.held.names == ("finger_joint1", "finger_joint2")


# ------------------------------------------------------------------ item 8: a false "unreachable"
TIGHT = """<mujoco model="tight">
  <worldbody>
    <body name="l1">
      <joint name="j1" type="hinge" axis="0 0 1" range="-0.1 0.1" limited="true"/>
      <geom type="capsule" fromto="0 0 0 1 0 0" size="0.02"/>
      <body name="l2" pos="1 0 0">
        <joint name="j2" type="hinge" axis="0 0 1" range="-0.1 0.1" limited="true"/>
        <geom type="capsule" fromto="0 0 0 0.8 0 0" size="0.02"/>
        <body name="l3" pos="0.8 0 0">
          <joint name="j3" type="hinge" axis="0 0 1" range="-0.1 0.1" limited="true"/>
          <geom type="capsule" fromto="0 0 0 0.6 0 0" size="0.02"/>
          <site name="tool" pos="0.6 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <custom><text name="fttestbed.task" data="xy"/></custom>
</mujoco>
"""


def test_panda_a_check_agrees_with_the_planner(capsys):
    code, out, err = cli(["scenario", "check", ROOT / "scenarios" / "panda_a.toml"], capsys)
    assert code == 0, err
    assert "panda_a.toml: ok" in out


def test_check_says_reachable_only_outside_the_limits(tmp_path, capsys):
    (tmp_path / "tight.xml").write_text(TIGHT)
    robot = ft.load_robot(tmp_path / "tight.xml")
    x, y = robot.forward(np.array([1.0, 1.0, 1.0])).position[:2]  # far outside +-0.1 rad
    s = tmp_path / "s.toml"
    s.write_text(f'name = "tight"\nrobot = "tight.xml"\njoint_limits = true\n[start]\nconfiguration_deg = [0, 0, 0]\n'
                 f'[goal]\nposition = [{x:.6f}, {y:.6f}]\n')
    code, _, err = cli(["scenario", "check", s], capsys)
    assert code == 2
    line = one_error_line(err)
    assert "reachable by robot 'tight' only outside its enforced joint limits" in line
    far = tmp_path / "far.toml"
    far.write_text(s.read_text().replace(f"position = [{x:.6f}, {y:.6f}]", "position = [5.0, 0.0]"))
    code, _, err = cli(["scenario", "check", far], capsys)
    assert code == 2 and "is unreachable by robot 'tight' (best task residual" in one_error_line(err)


def readme_api_block() -> str:
    text = (ROOT / "README.md").read_text()
    head = text.index("From Python, the flat API")
    start = text.index("```python\n", head) + len("```python\n")
    return text[start:text.index("```", start)]


def test_readme_api_block_runs(monkeypatch):
    """The README's API block runs as written (from the checkout root), and the random scenario
    its comment offers plans quickly (issue #20 item 8: seed 3 ended in PlanningError)."""
    import re

    block = readme_api_block()
    monkeypatch.chdir(ROOT)
    namespace: dict = {}
    exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102 - our own README
    assert namespace["out"].reached
    seed = int(re.search(r"ft\.random_scenario\(seed=(\d+)\)", block).group(1))
    plan = ft.plan(ft.random_scenario(seed=seed), time_budget_s=20)
    assert plan.tolerant_joints


def test_api_entry_arguments_raise_ft_errors(pa10):
    with pytest.raises(ft.InputError, match=r"scenario: expected a Scenario, got the path 'path.toml'"):
        ft.plan("path.toml")
    with pytest.raises(ft.InputError, match=r"scenario: expected a Scenario .* got NoneType"):
        ft.plan(None)
    with pytest.raises(ft.InputError, match=r"^pose: expected fttestbed.Pose"):
        ft.self_motion_manifolds(pa10, "x", rng=np.random.default_rng(0))
    with pytest.raises(ft.InputError, match=r"^robot: expected fttestbed.Robot"):
        ft.self_motion_manifolds("pa10", "x", rng=np.random.default_rng(0))


# ------------------------------------------------------------------ integers with an upper bound
@pytest.mark.parametrize("key,value,bound", [("ik_seeds", 1_000_000_000, "<= 100000"),
                                             ("path_samples", 100_000_000, "<= 10000"),
                                             ("max_pairs", 10**30, "<= 10000"),
                                             ("seed", 2**64, "<= 9223372036854775807")])
def test_huge_planner_integers_are_refused(key, value, bound, tmp_path, capsys):
    s = tmp_path / "s.toml"
    s.write_text(PLANAR.read_text() + f"[planner]\n{key} = {value}\n")
    code, _, err = cli(["plan", s, "-o", tmp_path / "p.json"], capsys)
    assert code == 2
    assert f"planner.{key}: must be {bound}, got {value}" in one_error_line(err)
    assert not (tmp_path / "p.json").exists()


@pytest.mark.parametrize("argv", [
    ["measure", "--robot", "pa10", "--samples", "1000000000"],
    ["audit", str(PLANAR), "--path", "x.npz", "--instants", "10000000", "-o", "a.json"],
    ["render", str(PLANAR), "-o", "v.mp4", "--snapshots", "100000"],
    ["plan", str(PLANAR), "-o", "p.json", "--seed", str(2**70)],
])
def test_huge_cli_integers_are_refused_before_any_work(argv, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = cli(argv, capsys)
    assert code == 2 and "expected " in one_error_line(err) and ".." in err
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ minor: warnings, messages
def test_no_raw_warnings_reach_the_user(tmp_path, capsys):
    code, _, err = cli(["manifolds", "--robot", "pa10", "--position", "0.5", "0", "0.8",
                        "--euler-zxz", "0", "0", "0"], capsys)
    assert code == 0 and "Warning" not in err and err.strip() == ""
    code, _, err = cli(["manifolds", "--robot", "pa10", "--position", "1e308", "0", "0.8",
                        "--euler-zxz", "0", "0", "0"], capsys)
    assert code == 2 and "<= 1000 m" in one_error_line(err)


@pytest.mark.parametrize("line,key", [("position = [1e308, 0.0]", "goal.position[0]"),
                                      ("radius = 1e308", "obstacles[0].radius")])
def test_huge_coordinates_are_one_line(line, key, tmp_path, capsys):
    text = PLANAR.read_text()
    old = "position = [-2.065, -1.000]" if line.startswith("position") else "radius = 0.15"
    s = tmp_path / "s.toml"
    s.write_text(text.replace(old, line, 1))
    code, _, err = cli(["plan", s, "-o", tmp_path / "p.json"], capsys)
    assert code == 2 and f"{s}: {key}: |value| must be <= 1000 m" in one_error_line(err)


def test_tolerate_a_critical_joint_names_it_and_the_file(tmp_path, capsys):
    s = tmp_path / "t4.toml"
    s.write_text((ROOT / "scenarios" / "paper_a.toml").read_text() + "\n[planner]\ntolerate = [4]\n")
    code, _, err = cli(["plan", s, "-o", tmp_path / "p.json"], capsys)
    line = one_error_line(err)
    assert code == 2 and line.startswith(f"fttestbed: error: {s}: planner.tolerate:")
    assert "requested: 4; critical: 4" in line and "H_1" not in line


# ------------------------------------------------------------------ found by the hostile pass
def test_outputs_never_replace_a_device_or_directory(tmp_path, capsys):
    """``plan -o /dev/full`` (as root) renamed the plan over the device node and said "wrote"."""
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    folder = tmp_path / "d"
    folder.mkdir()
    for dest in (fifo, folder):
        code, _, err = cli(["plan", PLANAR, "-o", dest], capsys)
        assert code == 2 and "is not a regular file" in one_error_line(err)
        code, _, err = cli(["scenario", "random", "--seed", "1", "-o", dest], capsys)
        assert code == 2 and "is not a regular file" in one_error_line(err)
    assert fifo.is_fifo() and folder.is_dir() and list(folder.iterdir()) == []
    with pytest.raises(OSError, match="not a regular file"):
        atomic_write(fifo, b"x")


def test_random_scenario_spread_is_bounded(capsys):
    code, _, err = cli(["scenario", "random", "--seed", "1", "--spread", "1e308"], capsys)
    assert code == 2 and "spread: must be <= 6.28319 [rad]" in one_error_line(err)


def test_empty_output_name_and_symlink_loops_are_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for argv, text in ((["plan", PLANAR, "-o", ""], "output '' is not a file name"),
                       (["simulate", PLANAR, "--json", "."], "output '.' is not a file name")):
        code, _, err = cli(argv, capsys)
        assert code == 2 and text in one_error_line(err)
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    code, _, err = cli(["plan", "a", "-o", "p.json"], capsys)  # was RuntimeError, exit 1
    assert code == 2 and "symbolic links" in one_error_line(err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b"]


def test_a_derived_output_that_is_a_directory_moves_nothing(tmp_path, capsys):
    (tmp_path / "v.gif").mkdir()
    code, _, err = cli(["render", PLANAR, "-o", tmp_path / "v.mp4", "--gif", "--fail-joint", "none",
                        "--size", "64x48"], capsys)
    assert code == 2 and "v.gif: exists and is not a regular file" in one_error_line(err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.gif"]
