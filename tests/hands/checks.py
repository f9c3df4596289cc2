"""Physics checks shared by the tests of built-in and loaded hands."""

from __future__ import annotations

import mujoco
import numpy as np

from unibyd.hands.morphology import random_qpos
from unibyd.hands.spec import HandModel


def step_seconds(hand: HandModel, data: mujoco.MjData, seconds: float) -> None:
    for _ in range(round(seconds / hand.model.opt.timestep)):
        mujoco.mj_step(hand.model, data)


def check_holds_pose(hand: HandModel) -> None:
    """1 s under gravity with the zero action (home targets): no NaN, wrist drift < 1 cm, joints still."""
    data = hand.make_data()
    assert data.ncon == 0, "links touching by construction must not collide"
    wrist = data.xpos[hand.model.body(hand.morphology.root).id].copy()
    step_seconds(hand, data, 1.0)
    assert np.all(np.isfinite(data.qpos)), "NaN in qpos"
    drift = np.linalg.norm(data.xpos[hand.model.body(hand.morphology.root).id] - wrist)
    assert drift < 0.01, f"wrist drifted {drift * 1e3:.2f} mm"
    assert np.abs(data.qpos - hand.home_qpos()).max() < 0.03
    assert np.abs(data.qvel).max() < 0.05


def check_tracks_targets(hand: HandModel, seed: int = 0) -> int:
    """Random targets without self-contact are reached within 0.02 rad / 2 mm; mimic followers track.

    Returns how many targets were checked (targets whose final pose has self-contact are skipped:
    there the links, not the controller, decide where the joint stops).
    """
    m = hand.model
    rng = np.random.default_rng(seed)
    checked = 0
    targets_adr = [m.jnt_qposadr[m.actuator_trnid[a, 0]] for a in range(m.nu)]
    for _ in range(6):
        target = random_qpos(m, rng)
        target[hand.wrist_qpos_adr] = rng.uniform(-0.05, 0.05, 6)
        data = hand.make_data()
        data.ctrl[:] = hand.ctrl_for(target)
        step_seconds(hand, data, 1.5)
        assert np.all(np.isfinite(data.qpos))
        if data.ncon:
            continue
        checked += 1
        err = np.abs(data.qpos[targets_adr] - data.ctrl)
        assert err.max() < 0.02, f"{m.actuator(int(err.argmax())).name} missed its target by {err.max():.4f}"
        for mj in hand.morphology.mimic:
            lead = data.qpos[m.jnt_qposadr[m.joint(mj.leader).id]]
            want = sum(c * lead**k for k, c in enumerate(mj.polycoef))
            got = data.qpos[m.jnt_qposadr[m.joint(mj.follower).id]]
            lo, hi = m.jnt_range[m.joint(mj.follower).id]
            assert abs(got - np.clip(want, lo, hi)) < 0.02, f"mimic {mj.follower} = {got:.3f}, want {want:.3f}"
    assert checked >= 2, "almost every random target ended in self-contact"
    return checked


def keypoints_at(hand: HandModel, finger_q: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """World positions of the tip_* and kp_* sites, keyed by site name, at a pose (home if None)."""
    m = hand.model
    data = mujoco.MjData(m)
    data.qpos[:] = hand.home_qpos() if finger_q is None else finger_q
    mujoco.mj_kinematics(m, data)
    names = [m.site(i).name for i in range(m.nsite)]
    return {n: data.site_xpos[i].copy() for i, n in enumerate(names) if n.startswith(("tip_", "kp_"))}
