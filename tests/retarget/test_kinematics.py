"""The differentiable FK equals MuJoCo's, and its Jacobians equal finite differences."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

from tests.retarget.conftest import hand, hand_sources, nudged
from unibyd.hands.morphology import random_qpos
from unibyd.retarget.kinematics import HandKinematics, exp_so3, rotation_from_6d, rotation_to_6d


def _random_state(h, rng):
    m = h.model
    qp = random_qpos(m, rng)
    qp[h.wrist_qpos_adr] = rng.normal(size=6) * 0.5
    d = mujoco.MjData(m)
    d.qpos[:] = qp
    mujoco.mj_kinematics(m, d)
    return qp, d


@pytest.mark.parametrize("source", hand_sources())
def test_fk_matches_mujoco_and_wrist_joints_round_trip(source: str) -> None:
    h = hand(source)
    kin = HandKinematics(h)
    rng = np.random.default_rng(1)
    m = h.model
    for _ in range(4):
        qp, d = _random_state(h, rng)
        p = torch.tensor(d.xpos[kin.root][None])
        rot = torch.tensor(d.xmat[kin.root].reshape(1, 3, 3))
        pose = kin.forward(p, rot, torch.tensor(qp[kin.var_qpos_adr][None]))
        sites = kin.points(pose, torch.tensor(m.site_bodyid), torch.tensor(m.site_pos))[0].numpy()
        np.testing.assert_allclose(sites, d.site_xpos, atol=1e-12)
        # the hand model's own wrist joints reproduce the root pose
        full = kin.qpos(d.xpos[kin.root][None], d.xmat[kin.root].reshape(1, 3, 3), qp[kin.var_qpos_adr][None])[0]
        d2 = mujoco.MjData(m)
        d2.qpos[:] = full
        mujoco.mj_kinematics(m, d2)
        np.testing.assert_allclose(d2.site_xpos, d.site_xpos, atol=1e-12)


@pytest.mark.parametrize("source", hand_sources())
def test_jacobian_matches_finite_differences(source: str) -> None:
    h = hand(source)
    kin = HandKinematics(h)
    m = h.model
    qp, d = _random_state(h, np.random.default_rng(2))
    p = torch.tensor(d.xpos[kin.root][None])
    rot = torch.tensor(d.xmat[kin.root].reshape(1, 3, 3))
    q = torch.tensor(qp[kin.var_qpos_adr][None])
    body, local = torch.tensor(m.site_bodyid), torch.tensor(m.site_pos)
    pose = kin.forward(p, rot, q)
    x = kin.points(pose, body, local)
    jac = kin.jacobian(pose, q, body, x)[0]
    bodies = torch.arange(1, m.nbody)
    jv, jw = kin.body_jacobians(pose, q, torch.zeros_like(bodies), bodies)
    eps = 1e-6
    for i in range(6 + kin.nv):
        pose2 = kin.forward(*nudged(p, rot, q, i, eps))
        fd = (kin.points(pose2, body, local)[0] - x[0]) / eps
        np.testing.assert_allclose(jac[..., i].numpy(), fd.numpy(), atol=2e-6)
        np.testing.assert_allclose(jv[..., i].numpy(), ((pose2.pos - pose.pos) / eps)[0, 1:].numpy(), atol=2e-6)
        # angular: vee of dR R^T
        dr = (pose2.rot[0] - pose.rot[0]) / eps @ pose.rot[0].transpose(-1, -2)
        omega = torch.stack([dr[:, 2, 1], dr[:, 0, 2], dr[:, 1, 0]], -1)
        np.testing.assert_allclose(jw[..., i].numpy(), omega[1:].numpy(), atol=1e-5)  # body 0: the world


def test_rotation_representations() -> None:
    w = torch.tensor([[0.3, -1.2, 0.7], [1e-10, 0.0, 0.0]], dtype=torch.float64)
    rot = exp_so3(w)
    np.testing.assert_allclose((rot @ rot.transpose(-1, -2)).numpy(), np.broadcast_to(np.eye(3), (2, 3, 3)), atol=1e-12)
    # the rotation about z by 90 degrees, by hand
    rz = exp_so3(torch.tensor([[0.0, 0.0, np.pi / 2]], dtype=torch.float64))[0].numpy()
    np.testing.assert_allclose(rz, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(rotation_from_6d(rotation_to_6d(rot)).numpy(), rot.numpy(), atol=1e-12)
