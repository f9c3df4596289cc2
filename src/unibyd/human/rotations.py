"""Quaternions in UniBYD's order (w, x, y, z) on top of SciPy's `Rotation` (which uses x, y, z, w)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

FloatArray = npt.NDArray[np.float64]


def rotation(quat_wxyz: npt.ArrayLike) -> Rotation:
    """SciPy rotation(s) from quaternions (..., 4) in w, x, y, z order."""
    q = np.asarray(quat_wxyz, dtype=np.float64)
    return Rotation.from_quat(q[..., [1, 2, 3, 0]])


def quat_wxyz(rot: Rotation) -> FloatArray:
    """Quaternions (..., 4) in w, x, y, z order with w >= 0."""
    q = np.asarray(rot.as_quat(), dtype=np.float64)[..., [3, 0, 1, 2]]
    return np.where(q[..., :1] < 0.0, -q, q)


def matrices(quat: npt.ArrayLike) -> FloatArray:
    """Rotation matrices (..., 3, 3) of quaternions (..., 4) (w, x, y, z)."""
    q = np.asarray(quat, dtype=np.float64)
    return rotation(q.reshape(-1, 4)).as_matrix().reshape((*q.shape[:-1], 3, 3))


def from_matrices(mat: npt.ArrayLike) -> FloatArray:
    """Quaternions (..., 4) (w, x, y, z) of rotation matrices (..., 3, 3)."""
    m = np.asarray(mat, dtype=np.float64)
    return quat_wxyz(Rotation.from_matrix(m.reshape(-1, 3, 3))).reshape((*m.shape[:-2], 4))


def to_local(points: FloatArray, pos: FloatArray, quat: FloatArray) -> FloatArray:
    """World points (T, K, 3) in the frames (pos (T, 3), quat (T, 4)) -> (T, K, 3)."""
    return np.einsum("tji,tkj->tki", matrices(quat), points - pos[:, None, :])


def to_world(local: FloatArray, pos: FloatArray, quat: FloatArray) -> FloatArray:
    """Local points (T, K, 3) or (K, 3) in the frames (pos (T, 3), quat (T, 4)) -> world (T, K, 3)."""
    loc = np.broadcast_to(local, (len(pos), *np.shape(local)[-2:]))
    return np.einsum("tij,tkj->tki", matrices(quat), loc) + pos[:, None, :]
