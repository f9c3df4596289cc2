"""Reward terms against hand-computed values."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from unibyd.mdp import rewards as R
from unibyd.mdp.targets import HandTargets
from unibyd.sim.tensors import HandTensors

CFG = R.RewardConfig()


def test_kernel_and_mean_abs() -> None:
    assert float(R.kernel(torch.tensor(0.01), CFG.wrist_pos)) == pytest.approx(0.1 * math.exp(-0.4))
    err = R.mean_abs(torch.tensor([[1.0, -1.0, 0.5]]), torch.tensor([[0.0, 0.0, 0.0]]))
    assert float(err[0]) == pytest.approx(2.5 / 3)


def test_contact_force_sums_magnitudes_of_fingertips_near_the_object() -> None:
    force = torch.tensor([[[2.0, 0, 0], [-4.0, 0, 0], [0, 8.0, 0]]])  # an opposing pinch: resultant 2 N
    distance = torch.tensor([[0.01, 0.025, 0.04]])  # weights 1, 0.5, 0
    assert R.force_weights(distance, 0.02, 0.03)[0].tolist() == pytest.approx([1.0, 0.5, 0.0])
    r = R.contact_force_reward(force, distance, CFG)
    assert float(r[0]) == pytest.approx(math.exp(-1 / (2 + 2 + 1e-5)))
    assert float(R.contact_force_reward(torch.zeros(1, 3, 3), distance, CFG)[0]) < 1e-30


def test_power_penalty_of_finger_joints() -> None:
    assert float(R.power(torch.tensor([[1.0, -2.0]]), torch.tensor([[3.0, 1.0]]))[0]) == 5.0


def test_action_reward_uses_real_dimensions_and_beta() -> None:
    policy = torch.tensor([[0.5, 3.0, 9.0]])  # clipped to 1; the last dimension is padding
    expert = torch.tensor([[0.0, 0.0, 0.0]])
    mask = torch.tensor([True, True, False])
    r = R.action_reward(policy, expert, mask, 0.5, CFG)
    assert float(r[0]) == pytest.approx(0.5 * 1.0 * math.exp(-5 * 0.75))


def test_total_reward() -> None:
    r = R.total_reward(torch.tensor([4.0, 4.0]), torch.tensor([True, False]), 0.5, 3.0, 20.0)
    assert r.tolist() == [0.5 * 4 + 3 * 20, 2.0]


def _hand(n: int = 1, f: int = 2, j: int = 3) -> HandTensors:
    z = lambda *s: torch.zeros((n, *s))
    q = torch.tensor([[1.0, 0, 0, 0]]).repeat(n, 1)
    return HandTensors(
        "right", z(3), q, z(3), z(3), z(6), z(6), z(6), z(j), z(j), z(j), z(f, 3), z(f, 3), z(f), z(n)[0], z(f),
        z(f, 3), q[:, None].repeat(1, f, 1),
    )  # fmt: skip


def _targets(h: HandTensors) -> HandTargets:
    n, f = h.fingertip_pos.shape[:2]
    return HandTargets(
        h.wrist_pos.clone(), h.wrist_quat.clone(), h.wrist_linvel.clone(), h.wrist_angvel.clone(), h.wrist_qpos.clone(),
        h.joint_pos.clone(), h.joint_vel.clone(), h.fingertip_pos.clone(), torch.zeros(n, f, dtype=torch.bool),
        torch.ones(n, f), torch.full((n, f), float("inf")), torch.zeros(n, 0),
    )  # fmt: skip


def test_perfect_tracking_earns_every_weight() -> None:
    h = _hand()
    terms = R.hand_rewards(h, _targets(h), ["thumb", "index"], CFG)
    weights = {
        "wrist_pos": 0.1,
        "wrist_rot": 0.6,
        "wrist_vel": 0.1,
        "wrist_angvel": 0.05,
        "joint_pos": 0.5,
        "joint_vel": 0.1,
    }  # the appendix's (joint_pos: ours, docs/deviations.md)
    for name, w in weights.items():
        assert float(terms[name][0]) == pytest.approx(w)
    assert float(terms["tip_thumb"][0]) == pytest.approx(0.9) and float(terms["tip_index"][0]) == pytest.approx(0.8)
    assert float(terms["power"][0]) == 0.0


def test_errors_decay_each_term_as_the_appendix_says() -> None:
    h = _hand()
    e = _targets(h)
    h = dataclasses.replace(
        h,
        wrist_pos=torch.tensor([[0.02, 0.0, 0.0]]),
        wrist_quat=torch.tensor([[math.cos(0.25), math.sin(0.25), 0.0, 0.0]]),  # 0.5 rad about x
        fingertip_pos=torch.tensor([[[0.01, 0.0, 0.0], [0.0, 0.0, 0.0]]]),
        joint_vel=torch.tensor([[3.0, 0.0, 0.0]]),
        joint_torque=torch.tensor([[2.0, 0.0, 0.0]]),
    )
    terms = R.hand_rewards(h, e, ["thumb", "index"], CFG)
    assert float(terms["wrist_pos"][0]) == pytest.approx(0.1 * math.exp(-40 * 0.02))
    assert float(terms["wrist_rot"][0]) == pytest.approx(0.6 * math.exp(-0.5), rel=1e-5)
    assert float(terms["tip_thumb"][0]) == pytest.approx(0.9 * math.exp(-100 * 0.01))
    assert float(terms["joint_vel"][0]) == pytest.approx(0.1 * math.exp(-0.1 * 1.0))
    assert float(terms["power"][0]) == pytest.approx(-0.5 * 6.0)


def test_dexmachinas_task_reward_is_a_product_and_off_by_default() -> None:
    z = torch.zeros(1, 3)
    q = torch.tensor([[1.0, 0, 0, 0]])
    turned = torch.tensor([[math.cos(0.1), 0.0, 0.0, math.sin(0.1)]])  # 0.2 rad about z
    assert "task" not in R.object_rewards(z, q, z, z, z, q, z, z, CFG)
    cfg = dataclasses.replace(CFG, task=5.0)
    terms = R.object_rewards(torch.tensor([[0.0, 0.0, 0.01]]), turned, z, z, z, q, z, z, cfg)
    assert float(terms["task"][0]) == pytest.approx(5.0 * math.exp(-20 * 0.01) * math.exp(-5 * 0.2), rel=1e-5)


def test_object_terms() -> None:
    z = torch.zeros(1, 3)
    q = torch.tensor([[1.0, 0, 0, 0]])
    terms = R.object_rewards(torch.tensor([[0.0, 0.0, 0.01]]), q, z + 0.3, z, z, q, z, z, CFG)
    assert float(terms["obj_pos"][0]) == pytest.approx(5.0 * math.exp(-0.8))
    assert float(terms["obj_rot"][0]) == pytest.approx(1.0)
    assert float(terms["obj_vel"][0]) == pytest.approx(0.1 * math.exp(-0.3))
