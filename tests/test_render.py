"""Off-screen rendering: mp4/GIF/snapshot outputs, failed-joint highlight, obstacles, errors."""

from __future__ import annotations

import imageio.v2 as imageio
import mujoco
import numpy as np
import pytest

import fttestbed as ft
from fttestbed.viz import camera, gl, render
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
        caption="synthetic PA-10", gif=True, snapshots=SNAPSHOTS, goal=GOAL,
        outcome=render.Verdict(True, 0.0, 0),
    )
    return res, read_frames(res.video_path)


#: Goal tool frame drawn in the fixture video: a point away from the arm, axes rotated.
GOAL = ft.Pose(np.array([0.45, -0.35, 0.35]), np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))


def strip_frames(res) -> list[np.ndarray]:
    strip = imageio.imread(res.snapshot_path)[..., :3]
    w = res.width
    return [strip[:, k * (w + render.SNAPSHOT_GAP) : k * (w + render.SNAPSHOT_GAP) + w] for k in range(SNAPSHOTS)]


def window(frame: np.ndarray, px: np.ndarray, half: int = 3) -> np.ndarray:
    """Pixels (n, 3) in a (2 half + 1)^2 window around pixel (column, row) ``px``."""
    c, r = int(round(px[0])), int(round(px[1]))
    return frame[max(r - half, 0) : r + half + 1, max(c - half, 0) : c + half + 1].reshape(-1, 3).astype(int)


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

    def flaky(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] > 8:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    real = render.blit_text
    monkeypatch.setattr(render, "blit_text", flaky)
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

    monkeypatch.setattr(gl, "_context_class", lambda backend: no_gl)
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


# ----------------------------------------------------------------------------- markers
def test_goal_triad_and_locked_link_at_projected_pixels(pa10_scene, pa10_video):
    """The goal frame's axes are drawn in their colours where the goal projects, and the
    locked link (joint 3's body) is red where it projects once the joint has locked."""
    res, _ = pa10_video
    first, last = strip_frames(res)[0], strip_frames(res)[-1]
    W, H = res.width, res.height
    length = None
    for k, (chan, others) in enumerate(((0, (1, 2)), (1, (0, 2)), (2, (0, 1)))):
        # sample the middle of each axis arrow's shaft; its colour must dominate nearby
        for L in (0.04, 0.07, 0.1, 0.13):
            tip = GOAL.position + L * GOAL.rotation[:, k]
            px = render.pixel_coords(pa10_scene, res.camera, tip[None], W, H)[0]
            pix = window(first, px)
            hit = (pix[:, chan] > 150) & np.all(pix[:, list(others)] < 110, axis=1)
            if hit.any():
                length = L
                break
        assert length is not None, f"goal triad axis {'xyz'[k]} not seen near {px}"
    robot = pa10_scene.robot
    model = pa10_scene.model
    data = mujoco.MjData(model)
    data.qpos[:] = robot.home + np.array([0.8, 0.3, 0.5, 0.5, 0.4, 0.3, 0.2])
    mujoco.mj_kinematics(model, data)
    body = model.jnt_bodyid[2]  # the link joint 3 moves: its drawn (group 2) geoms

    def link_points() -> np.ndarray:  # points along each drawn capsule's axis
        geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body and model.geom_group[g] == 2]
        s = np.linspace(-1.0, 1.0, 9)[:, None]
        return np.concatenate([data.geom_xpos[g] + s * model.geom_size[g, 1] * data.geom_xmat[g].reshape(3, 3)[:, 2]
                               for g in geoms])

    px = render.pixel_coords(pa10_scene, res.camera, link_points(), W, H)
    assert max(red_pixels(window(last, p, 4)[None]) for p in px) >= 40
    data.qpos[:] = robot.home
    mujoco.mj_kinematics(model, data)
    px = render.pixel_coords(pa10_scene, res.camera, link_points(), W, H)
    assert max(red_pixels(window(first, p, 4)[None]) for p in px) == 0  # not red before the lock


def test_auto_camera_keeps_whole_tool_path_in_frame(pa10_scene, pa10_video):
    res, _ = pa10_video
    robot = pa10_scene.robot
    _, q = linear(robot.home, robot.home + np.array([0.8, 0.3, 0.5, 0.5, 0.4, 0.3, 0.2]), DURATION, 41)
    tool = np.array([robot.forward(qk).position for qk in q])
    px = render.pixel_coords(pa10_scene, res.camera, np.vstack([tool, GOAL.position]), res.width, res.height)
    assert np.all(np.isfinite(px))
    assert np.all((px[:, 0] >= 0) & (px[:, 0] < res.width) & (px[:, 1] >= 0) & (px[:, 1] < res.height)), px
    # and the path is not a dot: it spans a fair part of the picture
    assert np.ptp(px[:, 0]) + np.ptp(px[:, 1]) > 0.2 * (res.width + res.height)


@pytest.mark.parametrize("preset", camera.CAMERAS)
def test_camera_presets_frame_the_path(pa10_scene, preset):
    robot = pa10_scene.robot
    _, q = linear(robot.home, robot.home + np.array([0.8, 0.3, 0.5, 0.5, 0.4, 0.3, 0.2]), 1.0, 21)
    cam = render.scene_camera(pa10_scene, q, 320, 240, camera=preset, goal=GOAL)
    tool = np.array([robot.forward(qk).position for qk in q])
    px = render.pixel_coords(pa10_scene, cam, tool, 320, 240)
    assert np.all((px >= 0) & (px < [320, 240])), (preset, px)


def test_projection_matches_renderer(pa10_scene, tmp_path):
    """pixel_coords agrees with mjr_render: a red marker sphere lands on its projected pixel."""
    robot = pa10_scene.robot
    model = pa10_scene.model
    cam = render.scene_camera(pa10_scene, [robot.home], 200, 150, camera="front")
    point = np.array([0.3, 0.2, 0.6])
    with gl.OffscreenRenderer(model, 200, 150) as r:
        data = mujoco.MjData(model)
        data.qpos[:] = robot.home
        mujoco.mj_kinematics(model, data)
        opt = mujoco.MjvOption()
        opt.geomgroup[:] = (0, 0, 0, 0, 0, 0)  # nothing but the marker
        r.update_scene(data, cam, opt)
        from fttestbed.viz import overlay

        overlay.add_sphere(r.scene, point, 0.02, (1.0, 0.0, 0.0, 1.0))
        img = r.render()
    rows, cols = np.nonzero(img[..., 0].astype(int) - img[..., 1] > 100)
    px = render.pixel_coords(pa10_scene, cam, point[None], 200, 150)[0]
    assert len(rows) > 3
    assert abs(cols.mean() + 0.5 - px[0]) < 1.0 and abs(rows.mean() + 0.5 - px[1]) < 1.0, (cols.mean(), rows.mean(), px)


def test_png_strip_is_deterministic(pa10_scene, tmp_path):
    robot = pa10_scene.robot
    t, q = linear(robot.home, robot.home + 0.3, 0.3, 4)
    kw = dict(fail_joint=2, fail_time=0.1, fps=10, width=128, height=96, snapshots=3, goal=GOAL,
              outcome=render.Verdict(False, 0.141, 0), caption="det")
    a = render.render_trajectory(pa10_scene, t, q, tmp_path / "a.gif", **kw)
    b = render.render_trajectory(pa10_scene, t, q, tmp_path / "b.gif", **kw)
    assert open(a.snapshot_path, "rb").read() == open(b.snapshot_path, "rb").read()
    assert np.array_equal(np.asarray(imageio.mimread(a.gif_path)), np.asarray(imageio.mimread(b.gif_path)))


def test_gl_context_classes_are_gl_contexts():
    """The renderer's GLContext protocol (make_current, free) is what the backend's class offers."""
    cls = gl._context_class(gl.backend_name())
    assert issubclass(cls, gl.GLContext)
    assert not issubclass(int, gl.GLContext)


def test_render_options_are_the_keyword_arguments(pa10_scene, tmp_path):
    """render_tracks with a RenderOptions draws what render_trajectory's keywords draw; the
    options are frozen and checked with the keyword arguments' one-line errors."""
    import dataclasses

    robot = pa10_scene.robot
    t, q = linear(robot.home, robot.home + 0.3, 0.3, 4)
    opts = render.RenderOptions(fps=10, width=128, height=96, snapshots=2, goal=GOAL, caption="opt", hold=0.1)
    track = render.Track(t, q, 2, 0.1, render.Verdict(True, 0.0, 0))
    a = render.render_tracks(pa10_scene, [track], tmp_path / "a.gif", opts)
    b = render.render_trajectory(pa10_scene, t, q, tmp_path / "b.gif", fail_joint=2, fail_time=0.1,
                                 outcome=render.Verdict(True, 0.0, 0), fps=10, width=128, height=96, snapshots=2,
                                 goal=GOAL, caption="opt", hold=0.1)
    assert a.frames == b.frames == 4 + 1
    assert open(a.snapshot_path, "rb").read() == open(b.snapshot_path, "rb").read()
    assert np.array_equal(np.asarray(imageio.mimread(a.gif_path)), np.asarray(imageio.mimread(b.gif_path)))
    with pytest.raises(dataclasses.FrozenInstanceError):
        opts.fps = 20
    with pytest.raises(ft.InputError, match=r"^fps: must be in \(0, 240\] \[Hz\], got 300.0$"):
        render.render_tracks(pa10_scene, [track], tmp_path / "c.gif", dataclasses.replace(opts, fps=300))
    assert not (tmp_path / "c.gif").exists()


def test_compare_two_panels_in_sync(pa10_scene, tmp_path):
    robot = pa10_scene.robot
    t1, q1 = linear(robot.home, robot.home + 0.4, 0.4, 5)
    t2, q2 = linear(robot.home, robot.home - 0.3, 0.2, 5)
    left = render.Track(t1, q1, 3, 0.1, render.Verdict(True, 0.0, 0))
    right = render.Track(t2, q2, outcome={"reached": False, "position_error_m": 0.2, "obstacle_contact_steps": 2})
    res = render.render_compare(pa10_scene, left, right, tmp_path / "c.gif", fps=10, width=160, height=120,
                                caption="cmp", snapshots=3, hold=0.2)
    gif = np.asarray(imageio.mimread(res.gif_path))
    assert res.frames == 5 + 2  # 0.4 s at 10 Hz, plus 0.2 s hold
    assert res.width == 2 * 160 + render.SNAPSHOT_GAP
    assert gif.shape[2] == res.width // 2
    strip = imageio.imread(res.snapshot_path)[..., :3]
    assert strip.shape[1] == 3 * res.width + 2 * render.SNAPSHOT_GAP
    last = strip[:, -res.width :]
    left_last, right_last = last[:, :160], last[:, -160:]
    assert red_pixels(left_last) > 30  # joint 3 locked in the left panel only
    assert red_pixels(right_last) < red_pixels(left_last) / 3


def test_verdict_text_and_colour():
    ok = render.Verdict(True, 2e-5, 0)
    assert ok.text() == "goal reached: 0.0 mm, 0 contacts" and ok.rgb == render.REACHED_RGB
    miss = render.Verdict.of({"reached": False, "position_error_m": 0.1412, "obstacle_contact_steps": 0})
    assert miss.text() == "goal missed by 141 mm" and miss.rgb == render.MISSED_RGB
    touched = render.Verdict(True, 0.0, 3)
    assert touched.text() == "goal reached: 0.0 mm, 3 contacts" and touched.rgb == render.MISSED_RGB
    with pytest.raises(ft.InputError, match="outcome: expected an Outcome"):
        render.Verdict.of({"reached": True})


def test_one_caption_line_per_frame(pa10_scene):
    robot = pa10_scene.robot
    t, q = linear(robot.home, robot.home + 0.1, 1.0, 3)
    model = pa10_scene.model
    panel = render._Panel(pa10_scene, model, render.Track(t, q, 7, 0.29), np.array([0.0, 0.5]), 0)
    assert panel.line("paper_a", 0.0) == ("paper_a: joint 7 locks at t = 0.29 s", render.TEXT_RGB)
    assert panel.line("paper_a", 0.5) == ("paper_a: joint 7 locked at t = 0.29 s", render.FAILED_TEXT_RGB)


@pytest.mark.parametrize(
    "value, expected",
    [("640x480", (640, 480)), ("320X240", (320, 240)), ((64, 48), (64, 48))],
)
def test_parse_size(value, expected):
    assert render.parse_size(value) == expected


@pytest.mark.parametrize("value", ["640", "641x480", "axb", "8x8", "20000x480"])
def test_parse_size_rejects(value):
    with pytest.raises(ft.InputError, match=r"size: expected WxH with even integers >= 16 \(e.g. 640x480\), got"):
        render.parse_size(value)


def test_unknown_camera_lists_presets(pa10_scene, tmp_path):
    with pytest.raises(ft.InputError, match="camera: unknown 'iso'; valid: auto, front, side, top"):
        render.render_trajectory(pa10_scene, [0.0], [pa10_scene.robot.home], tmp_path / "a.mp4", camera="iso")
    assert list(tmp_path.iterdir()) == []
