"""Rigid transforms in numpy (float64): 4x4 homogeneous matrices, URDF roll-pitch-yaw, axis-angle,
quaternions (w, x, y, z). Engine- and format-neutral: shared by the hand model, the URDF reader and
the articulated objects.
"""

from __future__ import annotations

import numpy as np


def make_transform(rot: np.ndarray | None = None, pos: np.ndarray | None = None) -> np.ndarray:
    """(4, 4) homogeneous transform from a (3, 3) rotation and a (3,) translation."""
    out = np.eye(4)
    if rot is not None:
        out[:3, :3] = np.asarray(rot, dtype=np.float64)
    if pos is not None:
        out[:3, 3] = np.asarray(pos, dtype=np.float64)
    return out


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes x, y, z) -> (3, 3) rotation ``Rz(y) @ Ry(p) @ Rx(r)``."""
    r, p, y = (float(v) for v in rpy)
    return axis_angle_to_matrix([0, 0, 1], y) @ axis_angle_to_matrix([0, 1, 0], p) @ axis_angle_to_matrix([1, 0, 0], r)


def matrix_to_rpy(rot: np.ndarray) -> np.ndarray:
    """Inverse of :func:`rpy_to_matrix`: (3, 3) -> (3,) roll, pitch, yaw in radians."""
    rot = np.asarray(rot, dtype=np.float64)
    pitch = np.arctan2(-rot[2, 0], np.hypot(rot[0, 0], rot[1, 0]))
    if np.hypot(rot[0, 0], rot[1, 0]) < 1e-12:  # gimbal lock: put everything into roll
        roll = np.arctan2(-rot[1, 2], rot[1, 1])
        yaw = 0.0
    else:
        roll = np.arctan2(rot[2, 1], rot[2, 2])
        yaw = np.arctan2(rot[1, 0], rot[0, 0])
    return np.array([roll, pitch, yaw])


def axis_angle_to_matrix(axis, angle_rad: float) -> np.ndarray:
    """Rodrigues: rotation of ``angle_rad`` about ``axis`` (normalised here) -> (3, 3)."""
    axis = np.asarray(axis, dtype=np.float64)
    n = np.linalg.norm(axis)
    if n < 1e-12:
        return np.eye(3)
    x, y, z = axis / n
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle_rad) * k + (1.0 - np.cos(angle_rad)) * (k @ k)


def quat_wxyz_to_matrix(quat) -> np.ndarray:
    """(4,) quaternion w, x, y, z (normalised here) -> (3, 3) rotation."""
    w, x, y, z = np.asarray(quat, dtype=np.float64) / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
