"""Pose: the paper's Euler System I (intrinsic z-x'-z''), quaternions, input validation."""

from __future__ import annotations

import numpy as np
import pytest

import fttestbed as ft
from fttestbed.kinematics.pose import EULER_CONVENTIONS


def rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def random_angles(rng, n):
    """(n, 3) System I angles [deg], away from the gimbal-lock b = 0 and b = 180."""
    return np.column_stack([rng.uniform(-179, 179, n), rng.uniform(1, 179, n), rng.uniform(-179, 179, n)])


def test_system_one_is_intrinsic_zxz():
    """Pose.from_euler default = Rz(a) Rx(b) Rz(c): rotations about z, the new x', the new z''."""
    rng = np.random.default_rng(0)
    for a, b, c in random_angles(rng, 200):
        pose = ft.Pose.from_euler([0.1, 0.2, 0.3], [a, b, c])
        expected = rz(np.radians(a)) @ rx(np.radians(b)) @ rz(np.radians(c))
        assert np.abs(pose.rotation - expected).max() < 1e-12
        np.testing.assert_array_equal(pose.position, [0.1, 0.2, 0.3])


def test_euler_round_trip():
    """euler() inverts from_euler for b in (0, 180) deg (where System I is unique)."""
    rng = np.random.default_rng(1)
    for angles in random_angles(rng, 200):
        np.testing.assert_allclose(ft.Pose.from_euler(np.zeros(3), angles).euler(), angles, atol=1e-9)


def test_quaternion_agrees_with_euler():
    """from_quaternion (w, x, y, z) and from_euler of the same rotation give the same matrix."""
    rng = np.random.default_rng(2)
    for angles in random_angles(rng, 100):
        pose = ft.Pose.from_euler(np.zeros(3), angles)
        wxyz = pose.quaternion_wxyz()
        assert abs(np.linalg.norm(wxyz) - 1) < 1e-12
        for scale in (1.0, -2.5):  # q and -q (any norm) are the same rotation
            again = ft.Pose.from_quaternion(np.zeros(3), scale * wxyz)
            assert np.abs(again.rotation - pose.rotation).max() < 1e-12
            assert pose.orientation_error(again) < 1e-7
    # a half-turn about z, written by hand
    half = ft.Pose.from_quaternion(np.zeros(3), [0, 0, 0, 1])
    assert np.abs(half.rotation - rz(np.pi)).max() < 1e-12


@pytest.mark.parametrize(
    "make,field",
    [
        (lambda: ft.Pose.from_euler([0, 0, 0], [0, np.nan, 0]), "euler angles"),
        (lambda: ft.Pose.from_euler([0, 0, 0], [0, 0]), "euler angles"),
        (lambda: ft.Pose.from_euler([0, np.inf, 0], [0, 0, 0]), "position"),
        (lambda: ft.Pose.from_euler([0, 0], [0, 0, 0]), "position"),
        (lambda: ft.Pose.from_euler([0, 0, 0], [0, 0, 0], "QXZ"), "convention"),
        (lambda: ft.Pose.from_quaternion([0, 0, 0], [1, 0, 0]), "quaternion_wxyz"),
        (lambda: ft.Pose.from_quaternion([0, 0, 0], [np.nan, 0, 0, 0]), "quaternion_wxyz"),
        (lambda: ft.Pose.from_quaternion([0, 0, 0], [0, 0, 0, 0]), "quaternion_wxyz"),
        (lambda: ft.Pose(np.zeros(4)), "pose.position"),
        (lambda: ft.Pose(np.zeros(3), np.eye(2)), "pose.rotation"),
        (lambda: ft.Pose(np.zeros(3), np.diag([1.0, 1.0, -1.0])), "pose.rotation"),
    ],
)
def test_bad_inputs_raise_input_error_naming_the_field(make, field):
    """Bad poses raise InputError (an FTError) whose one-line message starts with the field."""
    with pytest.raises(ft.InputError) as err:
        make()
    assert str(err.value).startswith(f"{field}"), str(err.value)
    assert "\n" not in str(err.value)


def test_unknown_convention_lists_valid_ones():
    with pytest.raises(ft.InputError) as err:
        ft.Pose.from_euler([0, 0, 0], [0, 0, 0], "abc")
    assert all(c in str(err.value) for c in EULER_CONVENTIONS)
