"""The appendix's constants, as literals: every reward weight and sensitivity, the annealing, the PPO
table, `S(t)`, the early stop, the shadow engine's support, UMR's `D_max`, the success test. Each
row is (what, the value the code holds, the paper's). The paper's form of a setting that our
`unibyd` default changes is read from `unibyd-paper` (`rl.extensions`); the default's own value is
checked beside it, so a change to either shows here."""

from __future__ import annotations

import math

import pytest

from unibyd.bench.methods import METHODS
from unibyd.bench.metrics import POS_TOL_M, ROT_TOL_RAD
from unibyd.mdp import curriculum as C
from unibyd.mdp.actions import D_MAX
from unibyd.rl.early_stop import EarlyStopConfig
from unibyd.rl.ppo import bound_loss
from unibyd.rl.runner import TrainConfig

DEFAULT = TrainConfig()
_make = METHODS["unibyd-paper"].config
assert _make is not None
PAPER = _make(DEFAULT)
R, P, CUR, SUP, TERM = PAPER.env.reward, PAPER.ppo, PAPER.curriculum, PAPER.env.shadow.gains, PAPER.env.termination

ROWS = [
    # imitation reward (appendix "Computation of the Imitation Reward"): weight, sensitivity
    ("wrist_pos", (R.wrist_pos.weight, R.wrist_pos.sensitivity), (0.1, 40.0)),
    ("wrist_rot", (R.wrist_rot.weight, R.wrist_rot.sensitivity), (0.6, 1.0)),
    ("wrist_vel", (R.wrist_vel.weight, R.wrist_vel.sensitivity), (0.1, 1.0)),
    ("wrist_angvel", (R.wrist_angvel.weight, R.wrist_angvel.sensitivity), (0.05, 1.0)),
    ("joint_vel", (R.joint_vel.weight, R.joint_vel.sensitivity), (0.1, 0.1)),
    ("tip_thumb", (R.tip_thumb.weight, R.tip_thumb.sensitivity), (0.9, 100.0)),
    ("tip_index", (R.tip_index.weight, R.tip_index.sensitivity), (0.8, 90.0)),
    ("tip_middle", (R.tip_middle.weight, R.tip_middle.sensitivity), (0.75, 80.0)),
    ("tip_ring", (R.tip_ring.weight, R.tip_ring.sensitivity), (0.6, 60.0)),
    ("tip_little", (R.tip_little.weight, R.tip_little.sensitivity), (0.6, 60.0)),
    ("contact_force", R.contact_force, 1.0),
    ("obj_pos", (R.obj_pos.weight, R.obj_pos.sensitivity), (5.0, 80.0)),
    ("obj_rot", (R.obj_rot.weight, R.obj_rot.sensitivity), (1.0, 3.0)),
    ("obj_vel", (R.obj_vel.weight, R.obj_vel.sensitivity), (0.1, 1.0)),
    ("obj_angvel", (R.obj_angvel.weight, R.obj_angvel.sensitivity), (0.1, 1.0)),
    ("power", R.power, 0.5),
    ("S_bonus", R.goal_bonus, 20.0),
    # annealing (main text, appendix table "Dynamic Control and Curriculum Parameters")
    ("T_decay", CUR.t_decay, 150.0),
    ("T_early", CUR.t_early, 100.0),
    ("gamma_scale", CUR.gamma_scale, 2.0),
    ("delta_min", CUR.delta_min, 0.2),
    ("delta_SR", CUR.delta_sr, 0.8),
    ("w_imi_max", CUR.w_imi_max, 1.0),
    ("w_imi_min", CUR.w_imi_min, 0.2),
    ("w_goal_max", CUR.w_goal_max, 3.0),
    ("w_goal_min", CUR.w_goal_min, 0.2),
    ("M", CUR.window, 100),
    ("c_start_entropy", CUR.entropy_start, 5e-4),
    # S(t) (appendix "Success and Failure Criteria"; T_tighten is ManipTrans's)
    ("S_final", CUR.s_final, 0.7),
    ("T_tighten", CUR.t_tighten, 3200.0),
    ("T_stable", TERM.t_stable, 3),
    ("N_min one hand", TERM.n_min_one_hand, 2),
    ("N_min two hands", TERM.n_min_two_hands, 3),
    # PPO table
    ("lr", P.lr, 5e-4),
    ("minibatch", P.minibatch, 1024),
    ("horizon", P.horizon, 32),
    ("optimisation epochs", P.epochs, 5),
    ("gamma", P.gamma, 0.99),
    ("GAE lambda", P.lam, 0.95),
    ("clip", P.clip, 0.2),
    ("c_vf", P.c_vf, 4.0),
    ("c_bound", P.c_bound, 0.1),
    ("max grad norm", P.max_grad_norm, 1.0),
    # shadow engine's support (appendix table)
    ("m_ref", SUP.m_ref, 0.03788),
    ("Kp_cfg", SUP.kp_cfg, 10.0),
    ("Kd_cfg", SUP.kd_cfg, 3.0),
    # early stopping (appendix "Early Stopping Strategy")
    ("delta_early", EarlyStopConfig().min_epochs, 150),
    ("slope windows", EarlyStopConfig().windows, (8, 32, 64)),
    ("delta_slope", EarlyStopConfig().threshold, 1e-4),
    # UMR, success test
    ("D_max", D_MAX, 22),
    ("PE limit [m]", POS_TOL_M, 0.03),
    ("OE limit [rad]", ROT_TOL_RAD, math.radians(30.0)),
]


@pytest.mark.parametrize(("what", "ours", "paper"), ROWS, ids=[r[0] for r in ROWS])
def test_the_appendix_constant(what: str, ours, paper) -> None:
    assert ours == pytest.approx(paper), what


def test_the_default_changes_only_what_its_extensions_name() -> None:
    """Where `unibyd` departs from the table above (docs/deviations.md), as literals."""
    d = DEFAULT
    assert (d.env.shadow.gains.kp_cfg, d.env.shadow.gains.kd_cfg) == (1000.0, 10.0)
    assert d.ppo.kl_target == 0.016 and d.ppo.c_bc == 1.0 and d.env.reward.action.weight == 1.0
    assert (d.env.reward.joint_pos.weight, d.env.reward.joint_pos.sensitivity) == (0.5, 5.0)
    assert d.env.obs.future == (1, 2, 3)
    for field in ("wrist_pos", "wrist_rot", "obj_pos", "tip_thumb"):  # the appendix's terms themselves unchanged
        assert getattr(d.env.reward, field) == getattr(R, field)
    assert d.curriculum == CUR and d.ppo.lr == P.lr


def test_the_schedules_at_hand_computed_points() -> None:
    assert C.shadow_beta(75, 150) == 0.5 and C.shadow_beta(150, 150) == 0.0 and C.shadow_beta(200, 150) == 0.0
    assert C.transition_factor(0.7, 0.2, 2.0) == pytest.approx(1.0) and C.transition_factor(
        0.3, 0.2, 2.0
    ) == pytest.approx(0.2)
    assert C.transition_factor(0.1, 0.2, 2.0) == 0.0
    assert C.reward_weights(50, 0.95, CUR) == (1.0, 0.0)  # e <= T_early: imitation
    assert C.reward_weights(120, 0.35, CUR) == (1.0, 0.0)  # e <= T_decay and SR <= delta_SR
    assert C.reward_weights(120, 0.9, CUR) == pytest.approx((0.2, 3.0))  # f = 1
    assert C.reward_weights(200, 0.35, CUR) == pytest.approx((0.7, 0.9))  # f = 0.3
    assert C.reward_weights(200, 0.1, CUR) == pytest.approx((1.0, 0.2))  # f = 0: the goal weight's floor
    assert C.tighten_scale(0, 3200, 0.7) == pytest.approx(1.0)
    assert C.tighten_scale(3200, 3200, 0.7) == pytest.approx(0.3 / (2 * math.e) + 0.7)  # 0.75518
    assert C.entropy_coef(75, 5e-4, 150) == pytest.approx(2.5e-4) and C.entropy_coef(300, 5e-4, 150) == 0.0
    import torch

    mu = torch.tensor([[1.5, -1.3, 0.5]])
    assert float(bound_loss(mu, 1.1)) == pytest.approx(0.4**2 + 0.2**2)
