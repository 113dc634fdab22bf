"""Off-screen rendering: mp4/GIF/snapshot outputs, failed-joint highlight, obstacles, errors."""

from __future__ import annotations

import imageio.v2 as imageio
import mujoco
import numpy as np
import pytest

import fttestbed as ft
from fttestbed.viz import render
from fttestbed.collision.scene import OBSTACLE_RGBA

FPS = 30
DURATION = 1.0
FAIL_TIME = 0.5
SNAPSHOTS = 4


def red_pixels(frame: np.ndarray) -> int:
    """Pixels of the bright-red failed link (r > 200, g < 80, b < 80)."""
    f = frame.astype(int)
    return int(np.sum((f[..., 0] > 200) & (f[..., 1] < 80) & (f[..., 2] < 80)))


def obstacle_pixels(frame: np.ndarray) -> int:
    """Pixels within 60 (per channel) of the obstacles' orange."""
    target = np.array(OBSTACLE_RGBA[:3]) * 255.0
    return int(np.sum(np.all(np.abs(frame.astype(float) - target) < 60, axis=-1)))


def read_frames(path) -> np.ndarray:
    with imageio.get_reader(str(path)) as reader:
        return np.array([f for f in reader])


def linear(q0: np.ndarray, q1: np.ndarray, duration: float, samples: int = 11):
    t = np.linspace(0.0, duration, samples)
    return t, q0 + np.outer(t / duration, q1 - q0)


@pytest.fixture(scope="module")
def pa10_scene() -> ft.Scene:
    robot = ft.load_robot("pa10")
    spheres = [
        ft.Sphere((0.55, 0.3, 0.9), 0.127),
        ft.Sphere((0.4, -0.45, 0.5), 0.127),
        ft.Sphere((-0.3, 0.4, 1.0), 0.127),
    ]
    return ft.Scene(robot, spheres)


@pytest.fixture(scope="module")
def pa10_video(pa10_scene, tmp_path_factory):
    """A 1 s PA-10 video (home -> bent pose), joint 3 locking at 0.5 s, with GIF and strip."""
    robot = pa10_scene.robot
    bent = robot.home + np.array([0.8, 0.3, 0.5, 0.5, 0.4, 0.3, 0.2])
    t, q = linear(robot.home, bent, DURATION)
    out = tmp_path_factory.mktemp("render") / "pa10.mp4"
    res = render.render_trajectory(
        pa10_scene, t, q, out, fail_joint=3, fail_time=FAIL_TIME, fps=FPS,
        caption="synthetic PA-10", gif=True, snapshots=SNAPSHOTS,
    )
    return res, read_frames(res.video_path)


def test_mp4_frame_count_and_size(pa10_video):
    res, frames = pa10_video
    assert abs(len(frames) - FPS * DURATION) <= 1
    assert len(frames) == res.frames
    assert frames.shape[1:] == (480, 640, 3)
    assert (res.width, res.height, res.fps) == (640, 480, FPS)
    assert res.wall_time > 0 and 0 < res.frame_time < res.wall_time


def test_failed_joint_highlighted_after_failure(pa10_video):
    res, frames = pa10_video
    times = np.arange(len(frames)) / FPS
    before = [red_pixels(f) for f, t in zip(frames, times) if t < FAIL_TIME - 1e-6]
    after = [red_pixels(f) for f, t in zip(frames, times) if t > FAIL_TIME + 1.0 / FPS]
    assert before and after
    assert min(after) > max(before) + 300, (max(before), min(after))


def test_obstacles_visible(pa10_video):
    _, frames = pa10_video
    assert obstacle_pixels(frames[0]) > 2000
    assert obstacle_pixels(frames[-1]) > 2000


def test_snapshot_strip(pa10_video):
    res, _ = pa10_video
    strip = imageio.imread(res.snapshot_path)
    assert strip.shape[0] == 480
    assert strip.shape[1] == SNAPSHOTS * 640 + (SNAPSHOTS - 1) * render.SNAPSHOT_GAP
    assert res.snapshot_path.endswith("pa10_snapshots.png")


def test_gif_readable(pa10_video):
    res, frames = pa10_video
    gif = np.asarray(imageio.mimread(res.gif_path))
    assert gif.shape[0] >= len(frames) // 3
    assert gif.shape[1:3] == (240, 320)


def test_no_temporary_files_left(pa10_video):
    res, _ = pa10_video
    from pathlib import Path

    names = sorted(p.name for p in Path(res.video_path).parent.iterdir())
    assert names == ["pa10.gif", "pa10.mp4", "pa10_snapshots.png"]


def test_planar3r_top_view(tmp_path):
    robot = ft.load_robot("planar3r")
    scene = ft.Scene(robot, [ft.Sphere((1.2, 1.2, 0.1), 0.2), ft.Sphere((-1.0, 1.0, 0.1), 0.25)])
    t, q = linear(robot.home, robot.home + np.array([0.5, -0.6, 0.8]), 0.5)
    res = render.render_trajectory(scene, t, q, tmp_path / "p3.gif", fail_joint=2, fail_time=0.25,
                                   fps=20, width=320, height=240)
    assert res.gif_path == res.video_path and res.frames == 11
    gif = np.asarray(imageio.mimread(res.gif_path))
    assert gif.shape[1:3] == (120, 160)
    assert red_pixels(gif[-1]) > red_pixels(gif[0]) + 30
    assert obstacle_pixels(gif[0]) > 200


def test_interrupted_render_leaves_nothing(pa10_scene, tmp_path, monkeypatch):
    robot = pa10_scene.robot
    t, q = linear(robot.home, robot.home + 0.3, 0.5)
    calls = {"n": 0}
    real = render._blit

    def flaky(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] > 8:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(render, "_blit", flaky)
    with pytest.raises(KeyboardInterrupt):
        render.render_trajectory(pa10_scene, t, q, tmp_path / "x.mp4", width=160, height=120, snapshots=2, gif=True)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(qpos=np.zeros((3, 6))), r"qpos: expected shape \(3, 7\)"),
        (dict(qpos=np.full((3, 7), np.nan)), "qpos: must be finite"),
        (dict(time=[0.0, 1.0, 0.5]), "time: must be non-decreasing"),
        (dict(time=[[0.0, 1.0, 2.0]]), r"time: expected shape \(T,\)"),
        (dict(fail_joint=8, fail_time=0.5), r"joint: 8 is not a joint of 'pa10'; valid: 1..7"),
        (dict(fail_time=0.5), "fail_time: given"),
        (dict(width=641), "width: must be even"),
        (dict(fps=0), r"fps: must be in \(0, 240\]"),
        (dict(out_path="x.avi"), "out_path: .* must end in one of .mp4, .gif"),
        (dict(snapshots=99), "snapshots: 99 > the 3 frames"),
    ],
)
def test_bad_input_raises_input_error(pa10_scene, tmp_path, kwargs, match):
    args = dict(time=[0.0, 0.05, 0.1], qpos=np.zeros((3, 7)), out_path=tmp_path / "bad.mp4", fps=20)
    args.update(kwargs)
    if not str(args["out_path"]).startswith(str(tmp_path)):
        args["out_path"] = tmp_path / args["out_path"]
    with pytest.raises(ft.InputError, match=match):
        render.render_trajectory(pa10_scene, **args)
    assert list(tmp_path.iterdir()) == []


def test_missing_gl_is_one_line_render_error(pa10_scene, tmp_path, monkeypatch):
    def no_gl(*args, **kwargs):
        raise mujoco.FatalError("an OpenGL platform library has not been loaded into this process\nmore text")

    monkeypatch.setattr(mujoco, "Renderer", no_gl)
    with pytest.raises(render.RenderError) as info:
        render.render_trajectory(pa10_scene, [0.0], [pa10_scene.robot.home], tmp_path / "a.mp4")
    msg = str(info.value)
    assert "\n" not in msg and "MUJOCO_GL" in msg and "OpenGL platform library" in msg
    assert isinstance(info.value, ft.FTError)
    assert list(tmp_path.iterdir()) == []


def test_shadows_off_is_faster(pa10_scene):
    off = render.frame_time(pa10_scene, width=320, height=240, shadows=False, repeats=3)
    on = render.frame_time(pa10_scene, width=320, height=240, shadows=True, repeats=3)
    assert off < on
