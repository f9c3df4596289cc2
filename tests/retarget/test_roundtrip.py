"""FK -> IK round trips: joint configurations sampled within limits are recovered from their keypoints."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

from tests.retarget.conftest import hand, hand_sources
from unibyd.hands.morphology import random_qpos
from unibyd.retarget.ik import IKConfig, solve
from unibyd.retarget.kinematics import HandKinematics
from unibyd.retarget.mapping import default_mapping


@pytest.mark.parametrize("source", hand_sources())
def test_round_trip(source: str) -> None:
    h = hand(source)
    kin = HandKinematics(h)
    m = h.model
    mapping = default_mapping(h)
    sid = [m.site(lk.site).id for lk in mapping.links]
    rng = np.random.default_rng(0)
    d = mujoco.MjData(m)
    targets, truth = [], []
    for _ in range(48):
        qp = random_qpos(m, rng)
        qp[h.wrist_qpos_adr] = rng.normal(size=6) * [0.1, 0.1, 0.1, 1.0, 1.0, 1.0]
        d.qpos[:] = qp
        mujoco.mj_kinematics(m, d)
        targets.append(d.site_xpos[sid].copy())
        truth.append(qp[kin.var_qpos_adr])
    targets_a, truth_a = np.array(targets), np.array(truth)
    init_w = np.array([1.0 if lk.kind != "tip" else 0.3 for lk in mapping.links])
    # configurations drawn uniformly over the joint ranges are nearest, on average, to mid-range (from
    # the home pose a Barrett finger drawn curled the other way is out of reach)
    res = solve(kin, m.site_bodyid[sid], m.site_pos[sid], mapping.weights(), targets_a, init_w,
                IKConfig(smooth_weight=0.0, max_iters=60, init="mid"))  # fmt: skip
    pose = kin.forward(torch.tensor(res.p), torch.tensor(res.rot), torch.tensor(res.q))
    got = kin.points(pose, torch.tensor(m.site_bodyid[sid]), torch.tensor(m.site_pos[sid])).numpy()
    err = np.linalg.norm(got - targets_a, axis=-1).max(axis=1)  # worst keypoint per frame [m]
    assert np.mean(err < 1e-3) >= 0.95, f"{h.name}: only {np.mean(err < 1e-3):.0%} of frames within 1 mm"
    assert np.median(err) < 1e-4
    # joints: recovered where the keypoints determine them (every variable here moves a mapped site)
    exact = err < 1e-4
    assert np.median(np.abs(res.q[exact] - truth_a[exact])) < 1e-3
    # limits are never violated and mimic followers follow their leaders
    assert np.all(res.q >= kin.lower.numpy() - 1e-12) and np.all(res.q <= kin.upper.numpy() + 1e-12)
    qpos = kin.qpos(res.p, res.rot, res.q)
    for mj in h.morphology.mimic:
        lead = qpos[:, m.jnt_qposadr[m.joint(mj.leader).id]]
        follow = qpos[:, m.jnt_qposadr[m.joint(mj.follower).id]]
        np.testing.assert_allclose(follow, sum(c * lead**k for k, c in enumerate(mj.polycoef)), atol=1e-12)
