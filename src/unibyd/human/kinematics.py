"""Time: resampling to another rate, and velocities by smoothed finite differences.

Positions (keypoints, wrist, object) are interpolated linearly, orientations by spherical linear
interpolation (SciPy's `Slerp`). Velocities are Savitzky-Golay derivatives (a local quadratic fit
over a short window, `human.savgol`), angular velocities the smoothed central differences of the rotation.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Slerp

from unibyd.errors import DemoError
from unibyd.human.demo import HandTrack, HumanDemo
from unibyd.human.rotations import quat_wxyz, rotation
from unibyd.human.savgol import savgol

FloatArray = npt.NDArray[np.float64]
SMOOTHING_WINDOW_S = 0.05
"""Default length of the smoothing window of velocities [s]."""


def _window(n: int, fps: float, window_s: float) -> int:
    w = max(3, round(window_s * fps) | 1)
    return min(w, n if n % 2 else n - 1)


def linear_velocity(pos: FloatArray, fps: float, window_s: float = SMOOTHING_WINDOW_S) -> FloatArray:
    """Velocity (T, ...) [m/s] of positions (T, ...) [m] sampled at `fps` [Hz]."""
    if len(pos) < 3:
        return np.asarray(np.gradient(pos, 1.0 / fps, axis=0)) if len(pos) > 1 else np.zeros_like(pos)
    w = _window(len(pos), fps, window_s)
    return savgol(pos, w, polyorder=min(2, w - 1), deriv=1, delta=1.0 / fps)


def angular_velocity(quat: FloatArray, fps: float, window_s: float = SMOOTHING_WINDOW_S) -> FloatArray:
    """World-frame angular velocity (T, 3) [rad/s] of orientations (T, 4) (w, x, y, z) at `fps` [Hz]."""
    n = len(quat)
    if n < 2:
        return np.zeros((n, 3))
    nxt = np.minimum(np.arange(n) + 1, n - 1)
    prv = np.maximum(np.arange(n) - 1, 0)
    steps = (nxt - prv).astype(np.float64)
    omega = (rotation(quat[nxt]) * rotation(quat[prv]).inv()).as_rotvec() * (fps / steps)[:, None]
    if n < 5:
        return omega
    w = _window(n, fps, window_s)
    return savgol(omega, w, polyorder=min(2, w - 1))


def resample(demo: HumanDemo, fps: float) -> HumanDemo:
    """The demo at `fps` [Hz] over the same time span (frames at k / fps from the first one)."""
    if not (np.isfinite(fps) and fps > 0):
        raise DemoError(f"resampling rate must be positive, got {fps}")
    t_old = np.arange(demo.num_frames) / demo.fps
    count = int(np.floor(demo.duration * fps + 1e-9)) + 1
    if count < 2:
        raise DemoError(f"a {demo.duration:.3f} s demo has fewer than 2 frames at {fps} Hz")
    t_new = np.arange(count) / fps
    hands = tuple(
        HandTrack(
            h.side,
            _interp(t_old, h.joints, t_new),
            _interp(t_old, h.wrist_pos, t_new),
            _slerp(t_old, h.wrist_quat, t_new),
        )
        for h in demo.hands
    )
    return dataclasses.replace(
        demo,
        hands=hands,
        obj_pos=_interp(t_old, demo.obj_pos, t_new),
        obj_quat=_slerp(t_old, demo.obj_quat, t_new),
        obj_angle=None if demo.obj_angle is None else _interp(t_old, demo.obj_angle, t_new),
        fps=float(fps),
        meta={**demo.meta, "resampled_from_fps": demo.meta.get("resampled_from_fps", demo.fps)},
    )


def _interp(t_old: FloatArray, values: FloatArray, t_new: FloatArray) -> FloatArray:
    flat = values.reshape(len(t_old), -1)
    out = np.empty((len(t_new), flat.shape[1]))
    for k in range(flat.shape[1]):
        out[:, k] = np.interp(t_new, t_old, flat[:, k])
    return out.reshape((len(t_new), *values.shape[1:]))


def _slerp(t_old: FloatArray, quat: FloatArray, t_new: FloatArray) -> FloatArray:
    return quat_wxyz(Slerp(t_old, rotation(quat))(np.clip(t_new, t_old[0], t_old[-1])))
