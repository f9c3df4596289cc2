"""The schedule formulas against hand-computed values, and the curriculum through all three phases."""

from __future__ import annotations

import math

import pytest

from unibyd.mdp.curriculum import (
    Curriculum,
    CurriculumConfig,
    entropy_coef,
    reward_weights,
    shadow_beta,
    tighten_scale,
    transition_factor,
)


def test_shadow_beta_decays_linearly_to_zero_at_t_decay() -> None:
    assert [shadow_beta(e, 150) for e in (0, 30, 75, 150, 400)] == pytest.approx([1.0, 0.8, 0.5, 0.0, 0.0])


def test_a_hold_keeps_beta_at_one_then_fades_to_zero_at_t_decay() -> None:
    got = [shadow_beta(e, 150, t_hold=30) for e in (0, 30, 90, 150, 400)]
    assert got == pytest.approx([1.0, 1.0, 0.5, 0.0, 0.0])  # (150 - 90) / (150 - 30) = 0.5


def test_transition_factor_is_clipped() -> None:
    assert transition_factor(0.1, 0.2, 2.0) == 0.0
    assert transition_factor(0.45, 0.2, 2.0) == pytest.approx(0.5)
    assert transition_factor(0.9, 0.2, 2.0) == 1.0


def test_tighten_scale_uses_twice_eulers_number() -> None:
    assert tighten_scale(0, 3200, 0.7) == pytest.approx(1.0)
    assert tighten_scale(3200, 3200, 0.7) == pytest.approx(0.3 / (2 * math.e) + 0.7)  # 0.7552
    assert tighten_scale(1e7, 3200, 0.7) == pytest.approx(0.7)


def test_entropy_coefficient_decays_linearly() -> None:
    assert entropy_coef(0, 5e-4, 150) == pytest.approx(5e-4)
    assert entropy_coef(75, 5e-4, 150) == pytest.approx(2.5e-4)
    assert entropy_coef(300, 5e-4, 150) == 0.0


def test_weights_follow_the_piecewise_formulas() -> None:
    c = CurriculumConfig()
    assert reward_weights(50, 0.95, c) == (1.0, 0.0)  # e <= T_early: imitation whatever SR
    assert reward_weights(120, 0.8, c) == (1.0, 0.0)  # T_early < e <= T_decay, SR <= delta_SR
    assert reward_weights(120, 0.85, c) == pytest.approx((0.2, 3.0))  # early trigger, f = 1
    assert reward_weights(160, 0.1, c) == pytest.approx((1.0, 0.2))  # after T_decay, f = 0
    assert reward_weights(160, 0.45, c) == pytest.approx((0.5, 1.5))  # f = 0.5
    assert reward_weights(160, 0.6, c) == pytest.approx((0.2, 2.4))  # f = 0.8: w_imi at its floor


def _run(cur: Curriculum, epochs: int, success_rate: float) -> list[tuple[float, float, float]]:
    """`epochs` epochs with 20 episodes each at the given success rate; the schedule of each."""
    out = []
    for _ in range(epochs):
        k = round(20 * success_rate)
        cur.record([True] * k + [False] * (20 - k))
        cur.end_epoch(samples=64 * 32)
        s = cur.schedule()
        out.append((s.beta, s.w_imi, s.w_goal))
    return out


def test_scripted_success_rates_walk_through_the_three_phases() -> None:
    cur = Curriculum()
    # phase 1 (imitation-driven alignment): high SR is not enough before T_early
    early = _run(cur, 100, 0.9)
    assert all(tuple(w) == (1.0, 0.0) for _, *w in early) and early[-1][0] == pytest.approx(1 - 100 / 150)
    # ... and between T_early and T_decay only SR > delta_SR opens the transition
    stuck = _run(cur, 20, 0.5)
    # epoch 101: the window (last 100 episodes) still reads 0.82 > delta_SR, f = 1
    assert stuck[0][1:] == pytest.approx((0.2, 3.0))
    assert all(tuple(w) == (1.0, 0.0) for _, *w in stuck[1:])  # 0.74, then down to 0.5
    assert cur.schedule().strict
    # past T_decay (beta = 0, no shadow engine): phase 2, hybrid transition, weights follow SR
    _run(cur, 40, 0.1)
    s = cur.schedule()
    assert (s.beta, s.w_imi, s.w_goal, s.strict) == (0.0, 1.0, pytest.approx(0.2), False)
    _run(cur, 5, 0.45)  # the window now holds 100 episodes at 0.45
    assert (cur.schedule().w_imi, cur.schedule().w_goal) == pytest.approx((0.5, 1.5))
    # phase 3, autonomous exploration: imitation at its floor, goal at its maximum
    _run(cur, 5, 0.95)
    assert (cur.schedule().w_imi, cur.schedule().w_goal) == pytest.approx((0.2, 3.0))
    assert cur.epochs == 170  # S(t) at t = 170 epochs x 32 steps
    assert cur.schedule().scale == pytest.approx(0.3 * (2 * math.e) ** (-170 * 32 / 3200) + 0.7)


def test_state_round_trip_continues_the_same_curriculum() -> None:
    a = Curriculum()
    _run(a, 130, 0.85)
    b = Curriculum()
    b.load_state_dict(a.state_dict())
    assert b.schedule() == a.schedule()
    assert _run(a, 3, 0.3) == _run(b, 3, 0.3)


def test_sample_unit_counts_paper_epochs_of_samples() -> None:
    cur = Curriculum(CurriculumConfig(unit="samples"))
    cur.end_epoch(samples=75 * 4096 * 32)
    assert cur.progress == pytest.approx(75.0)
    assert cur.env_steps == pytest.approx(75 * 32)
    assert cur.schedule().beta == pytest.approx(0.5)
