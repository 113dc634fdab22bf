"""Cameras that frame a trial, and the projection of world points to pixels.

A camera preset is a viewing direction; the look-at point and distance always come from
fitting bounding spheres into the view frustum (``fit_camera``). What is fitted
(``framing_spheres``): the arm's drawn geoms at samples of the trajectory, the swept tool
path, the goal tool frame and the obstacles near the arm's path (clearance below
``NEAR_OBSTACLE_M`` at some sample); obstacles far from the motion are left to fall
outside the picture, so the arm fills the frame.

Presets (``CAMERAS``): ``front`` looks along -x, ``side`` along +y, ``top`` straight down,
and ``auto`` tries directions around the scene and keeps the one from which the tool path
and the goal are least hidden by obstacles and the tool path spans most of the picture
(``auto_view``). Planar (``xy``-task) arms get ``top`` for ``auto``.
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from ..errors import InputError

#: Camera presets accepted by ``--camera``.
CAMERAS = ("auto", "front", "side", "top")
#: (azimuth, elevation) [deg] of the fixed presets (azimuth = the horizontal look direction).
PRESET_VIEWS = {"front": (180.0, -15.0), "side": (90.0, -15.0), "top": (90.0, -90.0)}
#: Elevations [deg] (negative: looking down) and azimuth step [deg] the auto camera tries.
AUTO_ELEVATIONS = (-20.0, -35.0, -50.0)
AUTO_AZIMUTH_STEP = 15.0
#: Obstacles whose clearance to the arm falls below this at some framing sample are framed [m].
NEAR_OBSTACLE_M = 0.25
#: Extra room around the fitted spheres (1.0 = tight).
FRAME_MARGIN = 1.06
#: Trajectory samples used to find the arm's bounding spheres.
FRAMING_SAMPLES = 40
#: Geom groups drawn: 0 floor, 1 obstacles, 2 robot visuals; 3 (collision capsules) hidden.
VISIBLE_GROUPS = (1, 1, 1, 0, 0, 0)

MSG_BAD_CAMERA = "camera: unknown {value!r}; valid: " + ", ".join(CAMERAS)


class Framing(NamedTuple):
    """Bounding spheres a camera must keep in view."""

    centers: np.ndarray
    """(P, 3) sphere centres [m]."""
    radii: np.ndarray
    """(P,) sphere radii [m]."""
    tool_path: np.ndarray
    """(S, 3) tool positions [m] at the framing samples (for the auto direction)."""
    targets: np.ndarray = np.zeros((0, 3))
    """(S', 3) points the auto camera wants unoccluded: the tool path and the goal [m]."""
    occluders: np.ndarray = np.zeros((0, 4))
    """(O, 4) obstacle spheres (centre [m], radius [m]) that may hide a target."""


def check_camera(value: object) -> str:
    """A camera preset name, or InputError listing the valid ones."""
    if not isinstance(value, str) or value not in CAMERAS:
        raise InputError(MSG_BAD_CAMERA.format(value=value))
    return value


def robot_visual_geoms(model: mujoco.MjModel, obstacles: set[int]) -> np.ndarray:
    """Ids of the drawn robot geoms (not obstacles, not planes, not hidden groups)."""
    ids = [
        g
        for g in range(model.ngeom)
        if g not in obstacles
        and model.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE
        and VISIBLE_GROUPS[min(int(model.geom_group[g]), 5)]
    ]
    return np.array(ids, dtype=int)


def framing_spheres(scene, qs: np.ndarray, goal_position: np.ndarray | None = None,
                    tool_site: int = -1, all_obstacles: bool = False) -> Framing:
    """Spheres to keep in view for configurations ``qs`` (N, dof) [rad] of ``scene``.

    The robot's drawn geoms at up to FRAMING_SAMPLES rows of ``qs``, the tool site there
    (``tool_site`` id in ``scene.model``, -1 for none), the goal position, and the obstacles
    within NEAR_OBSTACLE_M of some sampled configuration (every obstacle with
    ``all_obstacles``; with no obstacle near, the nearest one).
    """
    model = scene.model
    data = mujoco.MjData(model)
    obstacle_ids = [int(i) for i in scene.obstacle_geom_ids]
    geoms = robot_visual_geoms(model, set(obstacle_ids))
    qs = np.atleast_2d(np.asarray(qs, dtype=float))
    idx = np.unique(np.linspace(0, len(qs) - 1, min(len(qs), FRAMING_SAMPLES)).round().astype(int))
    pts, rad, tool = [], [], []
    nearest = np.full(len(obstacle_ids), np.inf)
    centers = np.array([ob.center for ob in scene.obstacles], dtype=float).reshape(-1, 3)
    radii = np.array([ob.radius for ob in scene.obstacles], dtype=float)
    for k in idx:
        data.qpos[:] = qs[k]
        mujoco.mj_kinematics(model, data)
        p = data.geom_xpos[geoms].copy()
        r = model.geom_rbound[geoms]
        pts.append(p)
        rad.append(r)
        if tool_site >= 0:
            tool.append(data.site_xpos[tool_site].copy())
        if len(centers):  # bounding-sphere gap: a lower bound on the true clearance
            gap = np.linalg.norm(p[:, None, :] - centers[None], axis=-1) - r[:, None] - radii[None]
            nearest = np.minimum(nearest, gap.min(axis=0))
    tool_path = np.array(tool).reshape(-1, 3)
    if len(tool_path):
        pts.append(tool_path)
        rad.append(np.full(len(tool_path), 0.03))
    if goal_position is not None:
        pts.append(np.asarray(goal_position, dtype=float).reshape(1, 3))
        rad.append(np.array([0.08]))
    targets = [tool_path]
    if goal_position is not None:
        targets.append(np.asarray(goal_position, dtype=float).reshape(1, 3))
    if len(centers):
        near = np.ones(len(centers), bool) if all_obstacles else nearest < NEAR_OBSTACLE_M
        if not near.any():
            near[int(np.argmin(nearest))] = True
        pts.append(centers[near])
        rad.append(radii[near])
    occluders = np.column_stack([centers, radii]) if len(centers) else np.zeros((0, 4))
    return Framing(np.concatenate(pts), np.concatenate(rad), tool_path, np.concatenate(targets), occluders)


def _basis(view: tuple[float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    az, el = np.radians(view[0]), np.radians(view[1])
    fwd = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    up = np.array([-np.sin(el) * np.cos(az), -np.sin(el) * np.sin(az), np.cos(el)])
    return fwd, up, np.cross(fwd, up)


def visible_fraction(eye: np.ndarray, targets: np.ndarray, occluders: np.ndarray) -> float:
    """Fraction of ``targets`` (N, 3) [m] seen from ``eye`` (3,) past the spheres ``occluders`` (O, 4)."""
    if not len(targets):
        return 1.0
    if not len(occluders):
        return 1.0
    d = targets - eye  # (N, 3) rays eye -> target, parameter s in [0, 1]
    c, r = occluders[:, :3], occluders[:, 3]
    rel = c[None] - eye  # (1, O, 3)
    dd = np.sum(d * d, axis=-1)[:, None]  # (N, 1)
    s = np.clip(np.einsum("nk,nok->no", d, np.broadcast_to(rel, (len(d),) + rel.shape[1:])) / dd, 0.0, 1.0)
    closest = eye + s[..., None] * d[:, None, :]
    hit = (np.linalg.norm(closest - c[None], axis=-1) < r[None]) & (s < 0.999)
    inside = np.linalg.norm(targets[:, None, :] - c[None], axis=-1) < r[None]
    return float(np.mean(~np.any(hit & ~inside, axis=1)))


def auto_view(framing: Framing, planar: bool = False, fovy_deg: float = 45.0,
              aspect: float = 4 / 3) -> tuple[float, float]:
    """(azimuth, elevation) [deg] of the auto camera.

    Candidates every AUTO_AZIMUTH_STEP deg of azimuth at AUTO_ELEVATIONS; each is fitted
    (``fit_camera``) and scored by ``2 v + a``: v the fraction of the tool path and goal not
    hidden by an obstacle (ray-sphere test from the eye), a the share of the image the
    projected tool path spans (so the motion is seen across, not end-on). The first best
    candidate wins (deterministic). Planar arms get ``top``.
    """
    if planar:
        return PRESET_VIEWS["top"]
    best, best_view = -np.inf, (180.0, AUTO_ELEVATIONS[0])
    tan_v = np.tan(np.radians(fovy_deg) / 2.0)
    tan_h = tan_v * aspect
    path = framing.tool_path if len(framing.tool_path) else framing.targets
    for el in AUTO_ELEVATIONS:
        for az in np.arange(0.0, 360.0, AUTO_AZIMUTH_STEP):
            view = (float(az), float(el))
            cam = fit_camera(framing.centers, framing.radii, view, fovy_deg, aspect)
            fwd, up, right = _basis(view)
            eye = np.asarray(cam.lookat) - cam.distance * fwd
            v = visible_fraction(eye, framing.targets, framing.occluders)
            a = 0.0
            if len(path) >= 2:
                rel = path - eye
                depth = np.maximum(rel @ fwd, 1e-6)
                x, y = (rel @ right) / depth / tan_h, (rel @ up) / depth / tan_v
                a = float(np.ptp(x) * np.ptp(y)) / 4.0
            score = 2.0 * v + a
            if score > best + 1e-9:
                best, best_view = score, view
    return best_view


def view_of(camera: str, framing: Framing, planar: bool, fovy_deg: float = 45.0,
            aspect: float = 4 / 3) -> tuple[float, float]:
    """(azimuth, elevation) [deg] of a preset name."""
    camera = check_camera(camera)
    if camera == "auto":
        return auto_view(framing, planar, fovy_deg, aspect)
    return PRESET_VIEWS[camera]


def fit_camera(points: np.ndarray, radii: np.ndarray, view: tuple[float, float], fovy_deg: float,
               aspect: float, margin: float = FRAME_MARGIN) -> mujoco.MjvCamera:
    """A free camera at (azimuth, elevation) ``view`` [deg] that keeps every sphere in view.

    The look-at point starts at the centre of the spheres' bounding box and moves to the
    middle of their projection; the distance is the smallest that fits them all (times
    ``margin``) for the vertical field of view ``fovy_deg`` and ``aspect`` (width/height).
    """
    fwd, up, right = _basis(view)
    tan_v = np.tan(np.radians(fovy_deg) / 2.0)
    tan_h = tan_v * aspect
    r = np.asarray(radii, dtype=float)
    points = np.asarray(points, dtype=float)
    lookat = 0.5 * ((points - r[:, None]).min(axis=0) + (points + r[:, None]).max(axis=0))
    dist = 1.0
    for _ in range(6):  # the perspective projection depends on the distance: refine
        rel = points - lookat
        x, y, z = rel @ right, rel @ up, -(rel @ fwd)  # z > 0 towards the camera
        # a sphere fits when (|x| + r) <= tan * (depth - r), depth = dist - z
        dist = float(max(np.max(z + r + (np.abs(x) + r) / tan_h), np.max(z + r + (np.abs(y) + r) / tan_v)))
        dist *= margin
        depth = np.maximum(dist - z, 1e-6)
        sx_lo, sx_hi = ((x - r) / depth).min(), ((x + r) / depth).max()
        sy_lo, sy_hi = ((y - r) / depth).min(), ((y + r) / depth).max()
        lookat = lookat + (right * 0.5 * (sx_lo + sx_hi) + up * 0.5 * (sy_lo + sy_hi)) * dist
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = lookat
    cam.distance = max(dist, 1e-3)
    cam.azimuth = float(view[0])
    cam.elevation = float(view[1])
    return cam


def project(gl_camera: mujoco.MjvGLCamera, points: np.ndarray, width: int, height: int) -> np.ndarray:
    """Pixel coordinates (N, 2) (column, row; row 0 at the top) of world points (N, 3) [m].

    ``gl_camera`` is ``mjv_averageCamera(scene.camera[0], scene.camera[1])`` of an updated
    ``MjvScene``: in mono rendering mjr_render draws from the average of the two eyes (which
    sit +-ipd/2 apart). The projection is mjr_render's: a frustum whose half-width matches
    the image aspect.
    Points behind the camera get NaN.
    """
    pos = np.asarray(gl_camera.pos, dtype=float)
    fwd = np.asarray(gl_camera.forward, dtype=float)
    up = np.asarray(gl_camera.up, dtype=float)
    right = np.cross(fwd, up)
    near, top, bottom = float(gl_camera.frustum_near), float(gl_camera.frustum_top), float(gl_camera.frustum_bottom)
    center = float(gl_camera.frustum_center)
    half = float(gl_camera.frustum_width) or 0.5 * width / height * (top - bottom)
    rel = np.atleast_2d(np.asarray(points, dtype=float)) - pos
    z = rel @ fwd
    with np.errstate(divide="ignore", invalid="ignore"):
        xn = near * (rel @ right) / z
        yn = near * (rel @ up) / z
    col = (xn - (center - half)) / (2.0 * half) * width
    row = (top - yn) / (top - bottom) * height
    out = np.column_stack([col, row])
    out[z <= 0] = np.nan
    return out


__all__ = [
    "CAMERAS", "PRESET_VIEWS", "Framing", "check_camera", "framing_spheres", "auto_view", "view_of",
    "fit_camera", "project", "visible_fraction", "robot_visual_geoms", "VISIBLE_GROUPS", "MSG_BAD_CAMERA",
]
