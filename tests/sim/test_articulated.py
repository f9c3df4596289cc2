"""An articulated object in the scene (a box with a lid on a hinge, written by the test) and the
shadow engine driving its hinge: limits in radians, part masses, the PD pair that moves the hinge
only, numpy = torch, the CPU and Warp backends alike."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

from tests.human.arctic_layout import URDF, box_obj
from unibyd.human.object_urdf import read_object_urdf
from unibyd.human.objects import ObjectShape, search_dirs
from unibyd.sim.backend import make_backend
from unibyd.sim.physics import PhysicsConfig
from unibyd.sim.scene import HINGE, build_scene
from unibyd.sim.state import StateLayout, default_state
from unibyd.sim.support import ObjectTarget
from unibyd.sim.support_numpy import object_wrench_numpy

START = np.array([0.0, 0.0, 0.5])


@pytest.fixture(scope="module")
def lidded(tmp_path_factory: pytest.TempPathFactory) -> ObjectShape:
    """A 20 x 20 x 10 cm box (0.9 kg) whose 1 cm lid (0.1 kg) turns about the box's -z axis."""
    root = tmp_path_factory.mktemp("objects")
    (root / "box").mkdir()
    box_obj(root / "box" / "bottom.obj", [-0.1, -0.1, 0.0], [0.1, 0.1, 0.1])
    box_obj(root / "box" / "top.obj", [0.0, -0.1, 0.1], [0.2, 0.1, 0.11])
    (root / "box" / "box.urdf").write_text(URDF.format(name="box"))
    return ObjectShape.resolve(read_object_urdf(root / "box" / "box.urdf"), search_dirs([root]))


def _state(scene, angle: float = 0.0) -> np.ndarray:
    m = scene.model
    data = mujoco.MjData(m)
    scene.set_pose(data, {}, START, np.array([1.0, 0.0, 0.0, 0.0]), angle)
    out = default_state(m)
    mujoco.mj_getState(m, data, out, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    return out


def test_the_scene_has_the_hinge_in_radians_and_each_parts_mass(lidded: ObjectShape) -> None:
    scene = build_scene({}, lidded, None, START, physics=PhysicsConfig())
    m = scene.model
    j = m.joint(HINGE)
    np.testing.assert_allclose(j.range, [0.0, 2.5])  # the URDF's limits, radians (a spec reads degrees)
    assert (scene.hinge_qpos, scene.hinge_dof, m.nq, m.nv) == (7, 6, 8, 7)
    assert m.body_mass[scene.object_body] == pytest.approx(0.9) and m.body_mass[scene.object_body + 1] == pytest.approx(
        0.1
    )
    assert m.dof_damping[scene.hinge_dof] == pytest.approx(0.05) and len(scene.object_geoms) == 2
    data = mujoco.MjData(m)
    scene.set_pose(data, {}, START, np.array([1.0, 0.0, 0.0, 0.0]), np.pi / 2)
    mujoco.mj_kinematics(m, data)
    # the lid's far corner (0.2, 0.1, 0.11) turned a quarter about -z lies at (0.1, -0.2, 0.11)
    corner = data.xpos[scene.object_body + 1] + data.xmat[scene.object_body + 1].reshape(3, 3) @ [0.2, 0.1, 0.11]
    np.testing.assert_allclose(corner - START, [0.1, -0.2, 0.11], atol=1e-9)
    light = build_scene({}, lidded, None, START, physics=PhysicsConfig(object_mass=2.0))
    assert light.model.body_mass[2] == pytest.approx(0.2)  # the whole object's 2 kg, shared as the hints


def test_full_support_opens_the_lid_and_holds_the_box(lidded: ObjectShape) -> None:
    """Floating (no table), the box held at its start and the hinge driven to 1 rad: the lid gets
    there and the box does not move; with no support the object falls."""
    scene = build_scene({}, lidded, None, START, physics=PhysicsConfig())
    lay = StateLayout.of(scene.model)
    backend = make_backend(scene, 1, "cpu")
    backend.reset(np.zeros(1, dtype=np.int64), _state(scene)[None])
    pos, quat = torch.as_tensor(START[None]), torch.tensor([[1.0, 0.0, 0.0, 0.0]], dtype=torch.float64)
    goal = ObjectTarget.at_rest(pos, quat)
    goal = ObjectTarget(goal.pos, goal.quat, goal.linvel, goal.angvel, torch.tensor([1.0]), torch.tensor([0.0]))
    for _ in range(30):
        backend.set_object_support(goal, 1.0)
        backend.step()
    state = backend.get_state()[0]
    assert float(state[lay.qpos.start + scene.hinge_qpos]) == pytest.approx(1.0, abs=0.02)  # 1 deg
    assert float((state[lay.qpos.start : lay.qpos.start + 3] - pos[0]).norm()) < 2e-3  # the reaction held
    backend.reset(np.zeros(1, dtype=np.int64), _state(scene)[None])
    backend.set_object_support(goal, 0.0)
    for _ in range(30):
        backend.step()
    assert float(backend.get_state()[0, lay.qpos.start + 2]) < START[2] - 0.5  # 1 s of free fall


def test_the_hinge_pair_moves_the_hinge_only_and_numpy_is_torch(lidded: ObjectShape) -> None:
    scene = build_scene({}, lidded, None, START, physics=PhysicsConfig())
    backend = make_backend(scene, 4, "cpu")
    support = backend.support
    assert support is not None and support.bodies == 2
    rng = np.random.default_rng(0)
    states = np.stack([_state(scene, a) for a in rng.uniform(0.0, 2.0, 4)])
    lay = StateLayout.of(scene.model)
    states[:, lay.qvel] = rng.normal(0.0, 0.5, (4, scene.model.nv))
    st = torch.as_tensor(states)
    pos, quat = st[:, lay.qpos.start : lay.qpos.start + 3], st[:, lay.qpos.start + 3 : lay.qpos.start + 7]
    rest = ObjectTarget.at_rest(pos.clone(), quat.clone())
    driven = ObjectTarget(rest.pos, rest.quat, rest.linvel, rest.angvel, torch.full((4,), 1.2), torch.zeros(4))
    beta = torch.full((4,), 0.7, dtype=torch.float64)
    w_rest, w_driven = support.wrench(st, rest, beta), support.wrench(st, driven, beta)
    extra = w_driven - w_rest
    np.testing.assert_allclose(extra[:, 3:6], -extra[:, 9:12], atol=1e-12)  # the base takes the reaction
    np.testing.assert_allclose(extra[:, :3], 0.0, atol=1e-12)
    np.testing.assert_allclose(extra[:, 6:9], 0.0, atol=1e-12)
    axis = torch.tensor([0.0, 0.0, -1.0], dtype=torch.float64)  # at rest the hinge axis is the world's -z
    along = extra[:, 9:12] @ axis
    assert bool((torch.sign(along) == torch.sign(1.2 - st[:, lay.qpos.start + scene.hinge_qpos])).all())
    np.testing.assert_allclose(object_wrench_numpy(support, states, driven, beta), w_driven.numpy(), atol=1e-10)
    np.testing.assert_allclose(object_wrench_numpy(support, states, rest, beta), w_rest.numpy(), atol=1e-10)
    np.testing.assert_allclose(w_rest[:, 9:12], 0.0, atol=1e-12)  # not driven: no torque, the weight carried
    # by hand: beta (I (kp (e + dt de) + kd de) / (1 + kd dt + kp dt^2) + c w + f tanh(e / 0.02)), w the rate
    h, cfg, dt = support.hinge, support.cfg, support.hinge_dt
    assert h is not None and h.damping == pytest.approx(0.05) and h.friction == pytest.approx(0.0001)
    a, w = st[:, lay.qpos.start + scene.hinge_qpos], st[:, lay.qvel.start + scene.hinge_dof]
    kp, kd, e, de = 0.7 * cfg.hinge_kp, 0.7 * cfg.hinge_kd, 1.2 - a, -w
    pd = h.inertia * (kp * (e + dt * de) + kd * de) / (1 + kd * dt + kp * dt * dt)
    np.testing.assert_allclose(along, pd + 0.7 * (h.damping * w + h.friction * torch.tanh(e / 0.02)), rtol=1e-6)
    assert h.own_inertia > h.inertia > 0  # the base turns too: the pair meets less than the lid's own inertia


def test_warp_drives_the_hinge_as_the_cpu(lidded: ObjectShape) -> None:
    pytest.importorskip("mujoco_warp")
    scene = build_scene({}, lidded, None, START, physics=PhysicsConfig())
    lay = StateLayout.of(scene.model)
    pos, quat = torch.as_tensor(START[None]), torch.tensor([[1.0, 0.0, 0.0, 0.0]], dtype=torch.float64)
    rest = ObjectTarget.at_rest(pos, quat)
    goal = ObjectTarget(rest.pos, rest.quat, rest.linvel, rest.angvel, torch.tensor([0.8]), torch.tensor([0.0]))
    angles = {}
    for sim in ("cpu", "warp"):
        backend = make_backend(scene, 1, sim)
        backend.reset(np.zeros(1, dtype=np.int64), _state(scene)[None])
        for _ in range(10):
            backend.set_object_support(goal, 1.0)
            backend.step()
        angles[sim] = float(backend.get_state()[0, lay.qpos.start + scene.hinge_qpos])
    assert angles["cpu"] == pytest.approx(angles["warp"], abs=2e-3) and angles["cpu"] > 0.5
