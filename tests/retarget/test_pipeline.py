"""Whole demonstrations -> expert trajectories: synthetic demos everywhere, GRAB with ../shared."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.retarget.conftest import hand
from unibyd.human.synth.tasks import synthesize
from unibyd.retarget.expert import load_expert
from unibyd.retarget.ik import IKConfig
from unibyd.retarget.pipeline import RetargetConfig, retarget_demo


@pytest.fixture(scope="module")
def lift():
    return synthesize("lift", seed=0)


def test_expert_is_smooth_within_limits_saved_and_cached(lift, tmp_path) -> None:
    h = hand("five_finger_dexterous")
    cfg = RetargetConfig(fps=30.0)
    expert, report = retarget_demo(lift, {"right": h}, cfg, cache_dir=tmp_path)
    eh = expert.hand("right")
    m = h.model
    assert eh.qpos.shape == (expert.num_steps, m.nq) and eh.ctrl.shape == (expert.num_steps, m.nu)
    lim = m.jnt_limited.astype(bool)
    adr = m.jnt_qposadr[lim]
    assert np.all(eh.qpos[:, adr] >= m.jnt_range[lim, 0] - 1e-9) and np.all(
        eh.qpos[:, adr] <= m.jnt_range[lim, 1] + 1e-9
    )
    # bounded acceleration of the fingertips [m/s^2] (the demo's own motion is minimum-jerk)
    acc = np.diff(eh.fingertips, 2, axis=0) * expert.fps**2
    assert np.percentile(np.linalg.norm(acc, axis=-1), 99) < 30.0
    assert report.hands[0].fingertip_err_mm < 15.0
    assert report.hands[0].max_penetration_mm < 5.0
    # saved once, read back from the cache the second time
    again, rep2 = retarget_demo(lift, {"right": h}, cfg, cache_dir=tmp_path)
    assert rep2.cached and np.array_equal(again.hand("right").qpos, eh.qpos)
    path = expert.save(tmp_path / "x.npz")
    loaded = load_expert(path)
    assert loaded.hand("right").fingertip_roles == eh.fingertip_roles
    np.testing.assert_array_equal(loaded.obj_quat, expert.obj_quat)
    # another setting, another cache entry
    _, rep3 = retarget_demo(lift, {"right": h}, RetargetConfig(fps=20.0), cache_dir=tmp_path)
    assert not rep3.cached


def test_adam_solver_is_selectable(lift) -> None:
    h = hand("parallel_gripper")
    cfg = RetargetConfig(fps=10.0, contact=False, ik=IKConfig(solver="adam", adam_iters=400))
    _, report = retarget_demo(lift, {"right": h}, cfg)
    assert np.isfinite(report.hands[0].fingertip_err_mm)


def test_two_hand_demo_retargets_both_hands() -> None:
    demo = synthesize("handover_r2l", seed=0)
    right = hand("parallel_gripper")
    from unibyd.hands.load import load_hand

    left = load_hand("parallel_gripper", mirror=True)
    expert, report = retarget_demo(demo, {"right": right, "left": left}, RetargetConfig(fps=15.0))
    assert {h.side for h in expert.hands} == {"left", "right"}
    assert expert.hand("left").hand.endswith("left")
    assert json.loads(json.dumps(report.summary()))["frames"] == expert.num_steps


@pytest.mark.parametrize("name", ["shadow", "inspire"])
def test_grab_sequence_on_five_finger_hands(grab, object_dirs, shared_hand, name: str) -> None:
    demo = grab("cubesmall_lift")
    _, report = retarget_demo(demo, {"right": shared_hand(name)}, RetargetConfig(fps=30.0), object_dirs=object_dirs)
    r = report.hands[0]
    # dex-retargeting 0.5.0 on the same sequence: 11.9 mm (Shadow), 9.8 mm (Inspire) mean fingertip error
    assert r.fingertip_err_mm < {"shadow": 6.0, "inspire": 9.8}[name]
    assert r.fingertip_err_p95_mm < 20.0
    assert r.max_penetration_mm < 5.0  # MuJoCo's collision depth, object's convex pieces


def test_bad_inputs_raise_clear_errors(lift, tmp_path) -> None:
    from unibyd.retarget.expert import ExpertError
    from unibyd.retarget.mapping import MappingError

    with pytest.raises(ExpertError, match="no such expert"):
        load_expert(tmp_path / "none.npz")
    lift.save(tmp_path / "demo.npz")
    with pytest.raises(ExpertError, match="not an expert trajectory written by UniBYD"):
        load_expert(tmp_path / "demo.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ExpertError, match="not an expert trajectory"):
        load_expert(tmp_path / "junk.npz")
    two = synthesize("handover_r2l", seed=0)
    with pytest.raises(MappingError, match="no robot hand was given"):
        retarget_demo(two, {"right": hand("parallel_gripper")}, RetargetConfig(fps=10.0))
