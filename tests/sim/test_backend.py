"""The CPU backend against plain MuJoCo: exactness, determinism, batching, contact forces, divergence."""

from __future__ import annotations

import sys

import mujoco
import numpy as np
import pytest
import torch

from tests.sim.conftest import BOX_HALF, grip_state
from unibyd.hands.spec import HandModel
from unibyd.sim.backend import SimError, make_backend
from unibyd.sim.scene import Scene
from unibyd.sim.state import FULLPHYSICS


def _ctrl(hand: HandModel, q: np.ndarray, jaw: float) -> np.ndarray:
    q = q.copy()
    q[6:] = jaw
    return hand.ctrl_for(q)


def test_scene_has_the_physics_settings(scene: Scene) -> None:
    m = scene.model
    assert m.opt.timestep == pytest.approx(1 / 240)
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and m.opt.impratio == 10.0
    g = scene.object_geoms[0]
    assert m.geom_condim[g] == 4 and m.geom_friction[g][0] == 1.0
    assert m.body_mass[scene.object_body] == pytest.approx(1000 * (2 * BOX_HALF) ** 3)


def test_one_step_equals_plain_mujoco(scene: Scene, gripper: HandModel) -> None:
    """A control step is `substeps` mj_steps from the state with a zero warm-start; the tensors are the
    sensors MuJoCo computed in the last of them."""
    state, q = grip_state(scene, 0.0152, 0.05)
    ctrl = _ctrl(gripper, q, 0.005)
    backend = make_backend(scene, 1, nthread=1)
    backend.reset(np.zeros(1, dtype=np.int64), state[None])
    backend.set_ctrl(ctrl[None])
    model, data = scene.model, mujoco.MjData(scene.model)
    mujoco.mj_setState(model, data, state, FULLPHYSICS)
    data.ctrl[:] = ctrl
    for _ in range(3):
        backend.step()
        data.qacc_warmstart[:] = 0.0
        for _ in range(backend.substeps):
            mujoco.mj_step(model, data)
    expected = np.empty(mujoco.mj_stateSize(model, FULLPHYSICS))
    mujoco.mj_getState(model, data, expected, FULLPHYSICS)
    np.testing.assert_array_equal(backend.get_state()[0].numpy(), expected)
    sm = scene.sensors
    assert sm is not None
    ten = backend.tensors
    np.testing.assert_allclose(ten.obj_pos[0].numpy(), data.sensordata[sm.columns("object_pos")], atol=1e-7)
    tips = data.sensordata[sm.columns("right/tip_thumb", "right/tip_index")].reshape(2, 3)
    np.testing.assert_allclose(ten.hands["right"].fingertip_pos[0].numpy(), tips, atol=1e-7)


def test_reset_tensors_describe_the_reset_state(scene: Scene) -> None:
    state, _ = grip_state(scene, 0.03, 0.02)
    backend = make_backend(scene, 2, nthread=1)
    backend.reset(np.array([1]), state[None])
    model, data = scene.model, mujoco.MjData(scene.model)
    mujoco.mj_setState(model, data, state, FULLPHYSICS)
    mujoco.mj_forward(model, data)
    hand = backend.tensors.hands["right"]
    np.testing.assert_allclose(hand.wrist_pos[1].numpy(), data.xpos[model.body("right/palm").id], atol=1e-6)
    np.testing.assert_allclose(backend.tensors.obj_pos[1].numpy(), [0.0, 0.0, BOX_HALF + 0.02], atol=1e-7)
    np.testing.assert_allclose(hand.joint_pos[1].numpy(), [0.03, 0.03], atol=1e-7)
    assert backend.tensors.obj_pos[0, 2] == pytest.approx(BOX_HALF)  # env 0 still at the default state


def _run(scene: Scene, states: np.ndarray, ctrls: np.ndarray, steps: int, nthread: int) -> np.ndarray:
    backend = make_backend(scene, len(states), nthread=nthread)
    backend.reset(np.arange(len(states)), states)
    backend.set_ctrl(ctrls)
    for _ in range(steps):
        backend.step()
    return backend.get_state().numpy()


def test_determinism_and_batching(scene: Scene, gripper: HandModel) -> None:
    """Same states and controls -> the same result; N envs on 2 threads = each env alone."""
    envs = [grip_state(scene, 0.0152 + 0.002 * i, 0.05 + 0.01 * i) for i in range(3)]
    states = np.stack([s for s, _ in envs])
    ctrls = np.stack([_ctrl(gripper, q, 0.004 * i) for i, (_, q) in enumerate(envs)])
    batched = _run(scene, states, ctrls, 20, nthread=2)
    np.testing.assert_array_equal(batched, _run(scene, states, ctrls, 20, nthread=2))
    for i in range(3):
        np.testing.assert_array_equal(batched[i], _run(scene, states[i : i + 1], ctrls[i : i + 1], 20, nthread=1)[0])
    assert len({tuple(np.round(row, 6)) for row in batched}) == 3  # the envs did differ


def test_save_and_restore_is_exact(scene: Scene, gripper: HandModel) -> None:
    state, q = grip_state(scene, 0.0152, 0.05)
    backend = make_backend(scene, 2, nthread=2)
    backend.reset(np.arange(2), np.stack([state, state]))
    backend.set_ctrl(np.stack([_ctrl(gripper, q, 0.005)] * 2))
    for _ in range(10):
        backend.step()
    saved = backend.get_state()
    for _ in range(15):
        backend.step()
    first = backend.get_state()
    backend.reset(np.arange(2), saved)
    for _ in range(15):
        backend.step()
    assert torch.equal(first, backend.get_state())
    assert not torch.equal(first, saved)


def test_a_pressing_fingertip_reads_its_force_and_a_free_one_zero(scene: Scene, gripper: HandModel) -> None:
    state, q = grip_state(scene, 0.0152, 0.05)
    free, _ = grip_state(scene, 0.04, 0.05)
    backend = make_backend(scene, 2, nthread=1)
    backend.reset(np.arange(2), np.stack([state, free]))
    backend.set_ctrl(np.stack([_ctrl(gripper, q, 0.005), _ctrl(gripper, q, 0.04)]))
    for _ in range(60):
        backend.step()
    hand = backend.tensors.hands["right"]
    force = hand.fingertip_force[0].numpy().astype(np.float64)  # (2, 3): what each jaw exerts on the box
    weight = float(scene.model.body_mass[scene.object_body]) * 9.81
    assert abs(force[0, 1]) > 5.0 and force[0, 1] == pytest.approx(-force[1, 1], rel=1e-3)  # squeeze, opposed
    assert force[:, 2].sum() == pytest.approx(weight, rel=0.02)  # the jaws carry the box's weight
    assert (hand.fingertip_contacts[0] > 0).all() and hand.object_contacts[0] > 0
    assert torch.count_nonzero(hand.fingertip_force[1]) == 0 and hand.object_contacts[1] == 0
    assert backend.tensors.obj_pos[1, 2] == pytest.approx(BOX_HALF, abs=1e-3)  # the free box fell on the table


def test_a_diverging_env_is_reset_and_counted_and_the_others_go_on(scene: Scene, gripper: HandModel) -> None:
    envs = [grip_state(scene, 0.0152, 0.05 + 0.01 * i) for i in range(3)]
    states = np.stack([s for s, _ in envs])
    ctrls = np.stack([_ctrl(gripper, q, 0.005) for _, q in envs])
    reference = make_backend(scene, 3, nthread=2)
    backend = make_backend(scene, 3, nthread=2)
    for b in (reference, backend):
        b.reset(np.arange(3), states)
        b.set_ctrl(ctrls)
    push = np.zeros((3, 6))
    push[1, :3] = 1e12
    for k in range(6):
        backend.set_object_wrench(push if k == 3 else np.zeros((3, 6)))
        mask = backend.step()
        reference.step()
        assert mask.tolist() == ([False, True, False] if k == 3 else [False] * 3)
    assert backend.diverged_count == 1
    got, ref = backend.get_state().numpy(), reference.get_state().numpy()
    np.testing.assert_array_equal(got[[0, 2]], ref[[0, 2]])
    assert np.isfinite(got[1]).all() and got[1, 0] < ref[1, 0]  # env 1 restarted from its reset state


def test_bad_requests_are_named(scene: Scene) -> None:
    backend = make_backend(scene, 2, nthread=1)
    with pytest.raises(ValueError, match="states must be"):
        backend.reset(np.arange(2), np.zeros((2, 3)))
    with pytest.raises(SimError, match="unknown backend"):
        make_backend(scene, 1, "gpu")  # type: ignore[arg-type]
    with pytest.raises(SimError, match="num_envs"):
        make_backend(scene, 0)


def test_the_warp_backend_without_warp_names_the_extra(scene: Scene, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "mujoco_warp", None)  # as if not installed: its import fails
    with pytest.raises(SimError, match=r"pip install 'unibyd\[warp\]'"):
        make_backend(scene, 1, "warp")


def test_a_two_hand_scene_has_both_hands_in_the_tensors(box) -> None:
    from unibyd.hands.load import load_hand
    from unibyd.sim.physics import PhysicsConfig
    from unibyd.sim.scene import build_scene

    right, left = load_hand("five_finger_dexterous"), load_hand("five_finger_dexterous", mirror=True)
    scene = build_scene({"right": right, "left": left}, box, None, (0.0, 0.0, 0.0), physics=PhysicsConfig())
    backend = make_backend(scene, 3, nthread=1)
    backend.step()
    ten = backend.tensors
    assert set(ten.hands) == {"right", "left"}
    for side, hand in (("right", right), ("left", left)):
        h = ten.hands[side]
        nj = hand.model.nq - 6
        assert h.joint_pos.shape == (3, nj) and h.joint_torque.shape == (3, nj)
        assert h.fingertip_pos.shape == (3, 5, 3) and h.fingertip_force.shape == (3, 5, 3)
        assert h.wrist_quat.shape == (3, 4) and h.object_contacts.shape == (3,)
    assert ten.obj_pos.shape == (3, 3) and ten.time.shape == (3,)
