"""The benchmark's methods are what their names say: each rung of the paper's ladder differs from the
rung below in exactly its mechanism's fields (a diff of the resolved configs), the paper's methods
carry none of our extensions, Only-RL imitates nothing, and `unibyd bench methods --json` says so."""

from __future__ import annotations

import json

import pytest

from unibyd.bench.method_table import config_diff, describe, signals
from unibyd.bench.methods import GOAL_FIELDS, HAND_TERMS, LADDER, LSC_FIELDS, METHODS, OBJECT_TERMS, SHADOW_FIELDS
from unibyd.bench.runner import Budget, train_config
from unibyd.mdp.curriculum import Curriculum, reward_weights
from unibyd.rl.extensions import EXTENSIONS, active
from unibyd.rl.runner import TrainConfig

TINY = Budget(max_epochs=2, max_minutes=None, num_envs=4, eval_every=1, trials=2, t_decay=1.0, select_trials=2)
PAPER = ("base", "se", "gr", "gr_lsc", "se_gr", "unibyd-paper", "only_rl")


def _cfg(method: str) -> TrainConfig:
    return train_config(method, 0, TINY)


@pytest.mark.parametrize("rung", list(LADDER))
def test_each_rung_differs_from_the_one_below_in_exactly_its_mechanism(rung: str) -> None:
    below, fields = LADDER[rung]
    diff = config_diff(_cfg(below), _cfg(rung))
    assert set(diff) == set(fields), (rung, sorted(diff))


def test_the_ladder_reaches_unibyd_paper_both_ways_and_adds_one_mechanism_a_rung() -> None:
    # Table 2's rungs are "base with" their mechanisms; +SE+GR (Figure 5) builds on +SE
    assert set(config_diff(_cfg("se_gr"), _cfg("unibyd-paper"))) == set(LSC_FIELDS)
    assert set(config_diff(_cfg("base"), _cfg("unibyd-paper"))) == {*SHADOW_FIELDS, *GOAL_FIELDS, *LSC_FIELDS}
    sw = {m: describe(m, train_config("unibyd", 0, TINY))["switches"] for m in ("base", "se", "gr", "gr_lsc")}
    assert [sw[m]["action_blending"] and sw[m]["object_support"] for m in sw] == [False, True, False, False]
    assert [sw[m]["goal_reward"] for m in sw] == [False, False, True, True]
    assert [sw[m]["entropy_start"] for m in sw] == [0.0, 0.0, 0.0, 5e-4]
    assert [sw[m]["bound_loss"] for m in sw] == [0.0, 0.0, 0.0, 0.1]


@pytest.mark.parametrize("method", PAPER)
def test_the_papers_methods_carry_none_of_our_extensions(method: str) -> None:
    assert not any(active(_cfg(method)).values()), [k for k, v in active(_cfg(method)).items() if v]


def test_unibyd_is_unibyd_paper_with_every_extension_and_each_can_be_switched_off() -> None:
    u, p = _cfg("unibyd"), _cfg("unibyd-paper")
    assert all(active(u).values())
    paths = {path for e in EXTENSIONS.values() for path in e.paper}
    assert set(config_diff(p, u)) == paths  # nothing else sets them apart
    for name, ext in EXTENSIONS.items():
        off = _cfg(f"unibyd-without-{name}")
        assert set(config_diff(u, off)) == set(ext.paper), name
        assert [k for k, v in active(off).items() if not v] == [name]
    assert _cfg("linear_support") == _cfg("unibyd-without-support_decay")


def test_the_paper_form_holds_the_appendix_and_peer_values_literally() -> None:
    p = _cfg("unibyd-paper")
    assert (p.ppo.c_bc, p.env.reward.action.weight, p.env.shadow.stored_action) == (0.0, 0.0, "executed")
    assert (p.env.shadow.gains.kp_cfg, p.env.shadow.gains.kd_cfg, p.env.shadow.gains.m_ref) == (10.0, 3.0, 0.03788)
    assert not p.env.shadow.gains.gravity_compensation and p.env.shadow.support_decay == "linear"
    assert p.ppo.kl_target is None and p.ppo.lr == 5e-4 and p.network.init_log_std == -1.0
    assert p.env.obs.future == (1,) and p.env.reward.joint_pos.weight == 0.0 and p.env.reward.power_wrist
    assert p.env.termination.tip_check_near == float("inf") and p.env.termination.contact_count == "points"
    assert (p.env.termination.expert_touch, p.env.termination.expert_link, p.env.termination.contact_near) == (0, 0, 0)


def test_only_rl_learns_from_the_goal_reward_alone() -> None:
    c = _cfg("only_rl")
    r = c.env.reward
    assert all(getattr(r, k).weight == 0 for k in (*HAND_TERMS, *OBJECT_TERMS))
    assert (r.contact_force, r.power, r.action.weight, r.task, c.ppo.c_bc) == (0.0, 0.0, 0.0, 0.0, 0.0)
    assert not c.env.shadow.blend and r.goal_bonus == 20.0
    assert signals(c) == ["goal"]
    assert reward_weights(0, 0.0, c.curriculum) == (0.0, 3.0)  # the goal reward acts from the first epoch
    sched = Curriculum(c.curriculum).schedule()
    assert not sched.strict  # no fingertip test: it follows no hand
    row = describe("only_rl")
    assert not row["switches"]["action_blending"] and row["switches"]["behaviour_cloning"] == 0


def test_dexmachina_relies_on_the_sparse_goal_and_its_task_reward() -> None:
    d = _cfg("dexmachina")
    assert reward_weights(0, 0.0, d.curriculum) == (1.0, 3.0)
    assert {"goal", "task (DexMachina product)"} <= set(signals(d))
    assert not {"obj_pos", "joint_pos", "joint_vel", "wrist_vel", "behaviour_cloning"} & set(signals(d))
    r = d.env.reward
    assert (r.task, r.task_pos, r.task_rot) == (5.0, 20.0, 5.0) and r.wrist_pos.weight == r.tip_thumb.weight == 0.1
    assert not d.env.shadow.blend and d.env.shadow.support and d.env.shadow.gains.max_force == 50.0
    assert d.curriculum.t_hold == pytest.approx(0.2 * d.curriculum.t_decay)


def test_base_keeps_the_imitation_phase_failures_and_gr_moves_to_the_goal_phase() -> None:
    base, gr = Curriculum(_cfg("base").curriculum), Curriculum(_cfg("gr").curriculum)
    for c in (base, gr):
        c.epochs = 10  # far past T_decay (1 epoch here)
        c.record([True] * 100)
    assert base.schedule().strict and base.schedule().w_goal == 0.0
    assert not gr.schedule().strict and gr.schedule().w_goal > 0


def test_the_appendix_ablations_are_unibyd_with_one_setting_changed() -> None:
    u = _cfg("unibyd")
    one = {"no_bound": {"ppo.c_bound"}, "no_entropy": {"curriculum.entropy_start"},
           "no_anneal": {"curriculum.anneal"}, "lifted_contacts": {"env.termination.contact_lifted"},
           "no_vmorph": {"env.obs.morph"}, "t_decay_x0.5": {"curriculum.t_decay"}}  # fmt: skip
    for m, fields in one.items():
        assert set(config_diff(u, _cfg(m))) == fields, m
    assert set(config_diff(u, _cfg("lifted_fixed"))) == {"curriculum.anneal", "env.termination.contact_lifted"}
    assert _cfg("lifted_contacts").env.termination.contact_lifted == 0.01
    mt = _cfg("maniptrans")
    assert (mt.curriculum.t_gravity, mt.curriculum.friction_start) == pytest.approx((0.4 * mt.curriculum.t_decay, 3.0))
    assert METHODS["maniptrans"].imitator and mt.ppo.kl_target == 0.008


def test_bench_methods_json_lists_every_method(capsys) -> None:
    from unibyd.cli import main

    main(["bench", "methods", "--json"])
    rows = {r["method"]: r for r in json.loads(capsys.readouterr().out)}
    assert set(rows) == set(METHODS)
    assert rows["only_rl"]["signals"] == ["goal"] and rows["only_rl"]["extensions_on"] == []
    assert rows["unibyd"]["extensions_on"] == list(EXTENSIONS)
    assert set(rows["base"]["differs_from_unibyd_paper"]) == {*SHADOW_FIELDS, *GOAL_FIELDS, *LSC_FIELDS}
    assert not rows["retarget"]["trains"]
    with pytest.raises(SystemExit):
        main(["bench", "methods", "nope"])
