"""Where the IK starts and how its smoothness weighs each joint: the hinge levers against finite
differences, and the start pose's effect on the Barrett's grasp (GRAB data)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

from tests.retarget.conftest import hand, hand_sources
from unibyd.retarget.ik import MIN_LEVER, IKConfig
from unibyd.retarget.ik_problem import Problem
from unibyd.retarget.kinematics import HandKinematics
from unibyd.retarget.mapping import default_mapping
from unibyd.retarget.pipeline import RetargetConfig, retarget_demo


def _problem(h, cfg: IKConfig) -> tuple[Problem, list[int]]:
    kin = HandKinematics(h)
    mapping = default_mapping(h)
    sid = [h.model.site(lk.site).id for lk in mapping.links]
    body = torch.as_tensor(h.model.site_bodyid[sid], dtype=torch.long)
    local = torch.as_tensor(h.model.site_pos[sid])
    targets = torch.zeros((1, len(sid), 3), dtype=torch.float64)
    return Problem(kin, body, local, torch.as_tensor(mapping.weights()), targets, None, cfg), sid


@pytest.mark.parametrize("source", hand_sources())
def test_hinge_levers_are_the_fastest_keypoint_per_radian(source: str) -> None:
    """Each hinge's smoothness lever is the largest speed [m/rad] of a mapped keypoint when that joint
    variable moves at mid-range (MuJoCo finite differences, mimic followers included), at least
    `MIN_LEVER` (`hinge_lever=None`); slides count 1 m/m; a fixed `hinge_lever` replaces them all."""
    h = hand(source)
    prob, sid = _problem(h, IKConfig(hinge_lever=None))
    kin, m = prob.kin, h.model
    d = mujoco.MjData(m)
    q0 = kin.clamp(prob.q_rest.clone()).numpy()

    def sites(q: np.ndarray) -> np.ndarray:
        d.qpos[:] = kin.qpos(np.zeros((1, 3)), np.eye(3)[None], q[None])[0]
        mujoco.mj_kinematics(m, d)
        return d.site_xpos[sid].copy()

    eps = 1e-6
    for v in range(kin.nv):
        hi = q0.copy()
        hi[v] += eps
        lo = q0.copy()
        lo[v] -= eps
        speed = np.linalg.norm(sites(hi) - sites(lo), axis=-1).max() / (2 * eps)
        slide = bool(kin.is_slide[kin._indep_cols][v])
        want = 1.0 if slide else max(speed, MIN_LEVER)
        assert prob.lever2[6 + v].sqrt().item() == pytest.approx(want, rel=1e-4), kin.variable_names[v]
    fixed, _ = _problem(h, IKConfig(hinge_lever=0.03))
    hinge = ~kin.is_slide[kin._indep_cols]
    assert torch.allclose(fixed.lever2[6:][hinge].sqrt(), torch.tensor(0.03, dtype=torch.float64))


def _closing_dot(h, qpos: np.ndarray) -> float:
    """Cosine between the directions the Barrett's index and thumb tips move as they flex (< 0: they
    close towards each other) in hand-model configuration `qpos`."""
    m, d = h.model, mujoco.MjData(h.model)

    def tip_motion(site: str, joint: str) -> np.ndarray:
        out = []
        for dq in (0.0, -1e-3):  # flexing is towards the lower limit on this URDF
            d.qpos[:] = qpos
            d.qpos[m.jnt_qposadr[m.joint(joint).id]] += dq
            mujoco.mj_kinematics(m, d)
            out.append(d.site_xpos[m.site(site).id].copy())
        v = out[1] - out[0]
        return v / np.linalg.norm(v)

    return float(tip_motion("tip_index", "finger_2_med_joint") @ tip_motion("tip_thumb", "finger_3_med_joint"))


def test_barrett_index_opposes_the_thumb_from_the_home_start(grab, object_dirs, shared_hand) -> None:
    """GRAB `cubesmall_lift`, Barrett, the pinch before the first lift: started from the hand's home
    pose the IK's index closes towards the thumb in every frame; started from mid-range (the
    default) its spread goes on to 2.2-2.8 rad, where the index flexes the way the thumb does, in
    most frames (the spread hops between the two postures)."""
    demo, barrett = grab("cubesmall_lift"), shared_hand("barrett")
    pinch = slice(20, 40)  # 30 Hz frames where the human's thumb and index touch the cube, before it rises
    dots = {}
    for init in ("home", "mid"):
        cfg = RetargetConfig(fps=30.0, search=False, ik=IKConfig(init=init))
        expert, _ = retarget_demo(demo, {"right": barrett}, cfg, object_dirs=object_dirs)
        eh = expert.hand("right")
        assert np.asarray(eh.contacts)[pinch, :2].all()  # thumb and index touch there
        dots[init] = [_closing_dot(barrett, q) for q in eh.qpos[pinch]]
    assert max(dots["home"]) < -0.5
    assert np.mean(np.array(dots["mid"]) > 0.0) > 0.5  # most frames: not closing towards the thumb
