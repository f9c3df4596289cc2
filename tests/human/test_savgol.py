"""`human.savgol` is SciPy's `savgol_filter(axis=0, mode="interp")`, and differentiates a polynomial exactly."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import savgol_filter

from unibyd.human.savgol import savgol


@pytest.mark.parametrize(
    ("window", "polyorder", "deriv"), [(7, 2, 1), (7, 2, 0), (5, 2, 1), (3, 1, 1), (9, 3, 2), (3, 2, 0)]
)
def test_equals_scipy_on_noisy_signals(window: int, polyorder: int, deriv: int) -> None:
    x = np.random.default_rng(window + deriv).normal(size=(40, 5, 3)).cumsum(axis=0)
    ref = np.asarray(savgol_filter(x, window, polyorder, deriv=deriv, delta=0.25, axis=0, mode="interp"))
    np.testing.assert_allclose(savgol(x, window, polyorder, deriv, 0.25), ref, rtol=1e-10, atol=1e-10)


def test_a_quadratics_derivative_is_exact_to_the_ends() -> None:
    t = np.arange(30) / 120.0
    pos = 0.3 + 2.0 * t - 4.0 * t**2  # [m] at 120 Hz
    np.testing.assert_allclose(savgol(pos, 7, 2, deriv=1, delta=1 / 120), 2.0 - 8.0 * t, atol=1e-9)


def test_a_window_longer_than_the_signal_is_refused() -> None:
    with pytest.raises(ValueError, match="window 7"):
        savgol(np.zeros(5), 7, 2)
