"""The shipped Menagerie arm files (tests/data/menagerie, issue 22) compile and step cleanly.

Each is the published file minus its meshes (see the folder's README.md): reset to the
``home`` keyframe with its ctrl, 2000 steps must raise no MuJoCo warning, keep qpos finite
and hold the servoed arm within 0.05 rad of home (the published servos against gravity).
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

DATA = Path(__file__).parent / "data" / "menagerie"
FILES = sorted(DATA.glob("*.xml"))


def test_the_folder_ships_at_least_four_arms():
    assert len(FILES) >= 4
    assert (DATA / "README.md").exists()


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_steps_from_home_without_warnings(path):
    m = mujoco.MjModel.from_xml_path(str(path))
    assert m.nmesh == 0 and all(m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH for g in range(m.ngeom))
    d = mujoco.MjData(m)
    key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home")
    assert key >= 0, "every shipped arm keeps its home keyframe"
    mujoco.mj_resetDataKeyframe(m, d, key)
    home = d.qpos.copy()
    for _ in range(2000):
        mujoco.mj_step(m, d)
    assert [int(w.number) for w in d.warning] == [0] * len(d.warning)
    assert np.all(np.isfinite(d.qpos))
    hinges = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    adr = m.jnt_qposadr[hinges]
    assert np.abs(d.qpos[adr] - home[adr])[:7].max() < 0.05
