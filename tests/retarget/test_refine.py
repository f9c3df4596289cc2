"""Grasp refinement (`retarget.refine`): segments, ramps and offsets by hand; the search in physics
never picks an offset that tracks the object worse than none, and leaves the rest untouched."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from unibyd.hands.load import load_hand
from unibyd.human.rotations import matrices
from unibyd.retarget.kinematics import HandKinematics
from unibyd.retarget.refine import RefineConfig, _apply, _ramp_weights, held_segments, refine_expert


def test_held_segments_by_hand() -> None:
    contacts = np.zeros((20, 3), dtype=bool)
    contacts[2:9, :2] = True  # two fingers, frames 2-8: lifted at frame 5
    contacts[11:13, :2] = True  # too short (2 frames < 0.25 s at 10 Hz = 2.5)
    contacts[14:19, :] = True  # three fingers, frames 14-18, never lifted
    contacts[4, 1] = False  # one finger lifts off at frame 4: the first run splits
    z = np.zeros(20)
    z[5:9] = 0.05
    cfg = RefineConfig(min_fingers=2, lift=0.01, min_seconds=0.25)
    assert held_segments(contacts, z, cfg, fps=10.0) == [(5, 9)]
    assert held_segments(contacts, z + (np.arange(20) >= 14) * 0.02, cfg, 10.0) == [(5, 9), (14, 19)]


def test_ramp_weights_by_hand() -> None:
    w = _ramp_weights([(5, 8)], 12, ramp=2)
    assert w[0].tolist() == pytest.approx([0, 0, 0, 0, 0.5, 1, 1, 1, 0.5, 0, 0, 0])


def test_offsets_move_the_wrist_in_its_own_frame() -> None:
    from tests.mdp.conftest import synthetic_task

    task = synthetic_task("lift", "parallel_gripper")
    eh = task.expert.hands[0]
    hand = load_hand("parallel_gripper")
    kin = HandKinematics(hand)
    frames = np.array([3, 10])
    zero = np.zeros((2, 6 + kin.nv))
    p, rot, q = _apply(kin, eh, frames, zero)
    assert np.allclose(p, eh.wrist_pos[frames]) and np.allclose(rot, matrices(eh.wrist_quat[frames]))
    assert np.allclose(q, eh.qpos[frames][:, kin.var_qpos_adr])
    off = zero.copy()
    off[:, :3] = [0.01, 0.0, -0.02]
    off[:, 3:6] = [0.0, 0.0, 0.1]
    p2, rot2, _ = _apply(kin, eh, frames, off)
    r0 = matrices(eh.wrist_quat[frames])
    assert np.allclose(p2 - p, np.einsum("rij,j->ri", r0, [0.01, 0.0, -0.02]))
    assert np.allclose(rot2, r0 @ Rotation.from_rotvec([0.0, 0.0, 0.1]).as_matrix())


def test_a_spoiled_grasp_is_repaired_and_other_frames_are_left() -> None:
    import dataclasses

    from tests.mdp.conftest import synthetic_task
    from unibyd.human.rotations import from_matrices
    from unibyd.retarget.outputs import pose_outputs

    task = synthetic_task("lift", "parallel_gripper")
    hand = load_hand("parallel_gripper")
    kin = HandKinematics(hand)
    eh, n = task.expert.hands[0], task.expert.num_steps
    off = np.zeros((n, 6 + kin.nv))
    off[:, 1] = 0.015  # the whole trajectory 15 mm off along the wrist's y: the jaws miss the box
    p, rot, q = _apply(kin, eh, np.arange(n), off)
    qpos = kin.qpos(p, rot, q)
    ctrl, tips = pose_outputs(hand, qpos)
    moved = dataclasses.replace(eh, wrist_pos=p, wrist_quat=from_matrices(rot), qpos=qpos, ctrl=ctrl, fingertips=tips)
    spoiled = dataclasses.replace(task.expert, hands=(moved,))
    cfg = RefineConfig(samples=24, starts=2, horizon=0.5, trans=0.02, ramp=0.1)
    assert task.shape is not None
    refined, reports = refine_expert(spoiled, {"right": hand}, task.shape, task.table, cfg, nthread=1)
    assert len(reports) == 1
    r = reports[0]
    assert r.error_before_mm > 30.0 and r.error_after_mm < 0.5 * r.error_before_mm  # measured: 46 -> 11 mm
    ramp = round(cfg.ramp * spoiled.fps)
    inside = np.zeros(n, dtype=bool)
    inside[max(r.start - ramp, 0) : r.end + ramp] = True
    assert (~inside).sum() >= 8  # frames before the grasp and after the release to compare
    a, b = spoiled.hands[0], refined.hands[0]
    assert np.allclose(a.qpos[~inside], b.qpos[~inside], atol=1e-9)
    assert np.allclose(a.ctrl[~inside], b.ctrl[~inside], atol=1e-9)
    assert not np.allclose(a.qpos[r.start : r.end], b.qpos[r.start : r.end])
    q = b.qpos[:, kin.var_qpos_adr]
    assert (q >= kin.lower.numpy() - 1e-9).all() and (q <= kin.upper.numpy() + 1e-9).all()  # joint limits hold
