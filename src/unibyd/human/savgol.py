"""Savitzky-Golay filtering along the first axis, as `scipy.signal.savgol_filter(..., axis=0,
mode="interp")` computes it, in numpy.

Written here because importing `scipy.signal` takes 2.7-3.2 s on this project's 2-core CPU (it
parses the docstrings of the whole package), more than retargeting a GRAB lift to a gripper; every
command that computes a velocity paid it. A test holds it equal to SciPy's to 1e-10.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def _fit_rows(window: int, polyorder: int, deriv: int, delta: float) -> FloatArray:
    """(window, window): row i gives the `deriv`-th derivative, at sample i of a window, of the
    least-squares polynomial of degree `polyorder` through the window's samples (spaced `delta`)."""
    x = np.arange(window, dtype=np.float64)
    vander = np.vander(x, polyorder + 1, increasing=True)  # (window, polyorder + 1)
    coeffs = np.linalg.pinv(vander)  # polynomial coefficients from the samples
    powers = np.arange(polyorder + 1)
    factor = np.array([math.perm(int(p), deriv) if p >= deriv else 0 for p in powers], dtype=np.float64)
    derived = factor * np.where(powers >= deriv, x[:, None] ** np.maximum(powers - deriv, 0), 0.0)
    return derived @ coeffs / delta**deriv


def savgol(x: npt.ArrayLike, window: int, polyorder: int, deriv: int = 0, delta: float = 1.0) -> FloatArray:
    """`x` (T, ...) filtered along axis 0 with an odd `window` <= T: each sample the `deriv`-th
    derivative of the degree-`polyorder` least-squares fit over the window centred on it; the first
    and last `window // 2` samples from the fit over the first and last full window."""
    a = np.asarray(x, dtype=np.float64)
    n, half = a.shape[0], window // 2
    if window % 2 == 0 or window > n or polyorder >= window:
        raise ValueError(f"savgol: window {window} must be odd, at most {n} samples and above polyorder {polyorder}")
    rows = _fit_rows(window, polyorder, deriv, delta)
    flat = a.reshape(n, -1)
    windows = np.lib.stride_tricks.sliding_window_view(flat, window, axis=0)  # (n - window + 1, C, window)
    out = np.empty_like(flat)
    out[half : n - half] = windows @ rows[half]
    out[:half] = rows[:half] @ flat[:window]
    out[n - half :] = rows[half + 1 :] @ flat[n - window :]
    return out.reshape(a.shape)
