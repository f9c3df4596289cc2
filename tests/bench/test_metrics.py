"""SR / PE / OE as the paper defines them, against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from unibyd.bench.metrics import episode_success, orientation_error, position_error, summarise


def test_errors_per_step() -> None:
    pe = position_error(np.array([[0.0, 0, 0], [0.03, 0.04, 0]]), np.zeros((2, 3)))
    np.testing.assert_allclose(pe, [0.0, 0.05])
    half = np.deg2rad(40) / 2
    oe = orientation_error(
        np.array([[1.0, 0, 0, 0], [np.cos(half), 0, np.sin(half), 0]]), np.array([[-1.0, 0, 0, 0]] * 2)
    )
    np.testing.assert_allclose(np.rad2deg(oe), [0.0, 40.0], atol=1e-6)


def test_success_uses_less_or_equal_at_every_step() -> None:
    assert episode_success(np.array([0.0, 0.03]), np.array([0.0, np.deg2rad(30)]))
    assert not episode_success(np.array([0.0, 0.0301, 0.0]), np.zeros(3))
    assert not episode_success(np.zeros(3), np.array([0.0, np.deg2rad(30.01), 0.0]))


def test_summary_averages_successful_episodes_only_and_defaults_when_none() -> None:
    ok = (np.array([0.01, 0.02]), np.deg2rad(np.array([10.0, 20.0])))
    failed = (np.array([0.01, 0.5]), np.zeros(2))
    m = summarise([ok, failed])
    assert (m.sr, m.episodes) == (0.5, 2)
    assert m.pe_cm == pytest.approx(1.5) and m.oe_deg == pytest.approx(15.0)
    none = summarise([failed])
    assert (none.sr, none.pe_cm, none.oe_deg) == (0.0, 3.0, pytest.approx(30.0))
    with pytest.raises(ValueError):
        summarise([])
