"""The object support against hand-computed wrenches, and tracking in physics."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from unibyd.hands.spec import HandModel
from unibyd.human.objects import ObjectShape
from unibyd.sim.backend import make_backend
from unibyd.sim.physics import PhysicsConfig
from unibyd.sim.quat import quat_angle, quat_mul, quat_to_matrix, quat_to_rotvec
from unibyd.sim.scene import build_scene
from unibyd.sim.state import default_state
from unibyd.sim.support import ObjectInertia, ObjectTarget, SupportConfig, support_wrench

T = lambda *x: torch.tensor([x], dtype=torch.float64)


def _axis_angle(axis, angle: float) -> torch.Tensor:
    axis = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    return torch.tensor([[np.cos(angle / 2), *(np.sin(angle / 2) * axis)]], dtype=torch.float64)


def test_quaternion_helpers() -> None:
    q = _axis_angle([1, 2, 2], 0.7)
    np.testing.assert_allclose(quat_to_rotvec(q)[0].numpy(), 0.7 * np.array([1, 2, 2]) / 3, atol=1e-12)
    np.testing.assert_allclose(quat_to_rotvec(-q)[0].numpy(), 0.7 * np.array([1, 2, 2]) / 3, atol=1e-12)
    assert float(quat_angle(q, quat_mul(_axis_angle([0, 0, 1], 0.3), q))[0]) == pytest.approx(0.3)
    rz = quat_to_matrix(_axis_angle([0, 0, 1], np.pi / 2))[0].numpy()
    np.testing.assert_allclose(rz @ [1, 0, 0], [0, 1, 0], atol=1e-12)


def test_support_wrench_matches_the_paper_formula_by_hand() -> None:
    """F = beta m/m_ref (Kp_cfg e + Kd_cfg de) + beta m g; tau = beta I (kp e_rot + kd de_rot)."""
    cfg = SupportConfig.paper()
    inertia = ObjectInertia(0.5, np.array([1e-3, 2e-3, 3e-3]), np.array([1.0, 0, 0, 0]))
    ident = T(1.0, 0, 0, 0)
    w = support_wrench(
        0.5, T(0.1, 0, 0), ident, T(0, 0, 0), T(0, 0, 0),
        T(0.11, 0, 0), _axis_angle([0, 0, 1], 0.2), T(0, 0.1, 0), T(0, 0, 0), inertia, cfg,
    )[0].numpy()  # fmt: skip
    scale = 0.5 * 0.5 / 0.03788
    np.testing.assert_allclose(w[:3], [scale * 10 * 0.01, scale * 3 * 0.1, 0.5 * 0.5 * 9.81], rtol=1e-9)
    np.testing.assert_allclose(w[3:], [0.0, 0.0, 0.5 * 3e-3 * (10 / 0.03788) * 0.2], rtol=1e-9, atol=1e-15)
    # beta = 0: nothing at all; the implicit form divides by 1 + kd dt + kp dt^2
    zero = support_wrench(0.0, T(0.1, 0, 0), ident, T(0, 0, 0), T(0, 0, 0), T(0.2, 0, 0), ident,
                          T(1, 0, 0), T(0, 0, 0), inertia, cfg)  # fmt: skip
    assert torch.count_nonzero(zero) == 0
    dt = 0.004
    imp = support_wrench(1.0, T(0, 0, 0), ident, T(0, 0, 0), T(0, 0, 0), T(0.01, 0, 0), ident, T(0, 0, 0),
                         T(0, 0, 0), inertia, SupportConfig(10, 3, gravity_compensation=False), dt=dt)  # fmt: skip
    kp, kd = 10 / 0.03788, 3 / 0.03788
    assert float(imp[0, 0]) == pytest.approx(0.5 * kp * 0.01 / (1 + kd * dt + kp * dt * dt))


def test_a_force_limit_caps_the_full_gain_force_before_beta_scales_it() -> None:
    """DexMachina's virtual controller: |F_pd| <= 50 N at full gains, then times beta; weight not capped."""
    inertia = ObjectInertia(0.5, np.array([1e-3, 2e-3, 3e-3]), np.array([1.0, 0, 0, 0]))
    ident = T(1.0, 0, 0, 0)
    cfg = SupportConfig(1000.0, 10.0, gravity_compensation=False, max_force=50.0)
    far = lambda beta: support_wrench(beta, T(0, 0, 0), ident, T(0, 0, 0), T(0, 0, 0), T(0.3, 0.4, 0), ident,
                                      T(0, 0, 0), T(0, 0, 0), inertia, cfg)[0, :3]  # fmt: skip
    # unlimited: 0.5 kg * 1000 / 0.03788 * 0.5 m = 6,600 N along (0.6, 0.8, 0)
    np.testing.assert_allclose(far(1.0).numpy(), [30.0, 40.0, 0.0], rtol=1e-9)
    np.testing.assert_allclose(far(0.25).numpy(), [7.5, 10.0, 0.0], rtol=1e-9)
    near = support_wrench(1.0, T(0, 0, 0), ident, T(0, 0, 0), T(0, 0, 0), T(0.001, 0, 0), ident, T(0, 0, 0),
                          T(0, 0, 0), inertia, cfg)[0, 0]  # fmt: skip
    assert float(near) == pytest.approx(0.5 * 1000 / 0.03788 * 0.001)  # 13.2 N: under the limit, unchanged


def test_full_support_holds_a_free_object_on_a_moving_target(gripper: HandModel, box: ObjectShape) -> None:
    """The hand far away; beta = 1 carries the box along a circle, beta = 0 lets it fall."""
    scene = build_scene({"right": gripper}, box, None, (0.5, 0.0, 0.3), physics=PhysicsConfig())
    backend = make_backend(scene, 2, nthread=1)
    start = default_state(scene.model)
    backend.reset(np.arange(2), np.stack([start, start]))
    ten = backend.tensors
    errors = []
    quat = torch.zeros((2, 4))
    for k in range(120):
        t = (k + 1) * backend.dt
        pos = torch.tensor([[0.5 + 0.05 * np.cos(t * 2 * np.pi) - 0.05, 0.05 * np.sin(t * 2 * np.pi), 0.3]] * 2)
        vel = torch.tensor([[-0.1 * np.pi * np.sin(t * 2 * np.pi), 0.1 * np.pi * np.cos(t * 2 * np.pi), 0.0]] * 2)
        quat = _axis_angle([0, 0, 1], 0.5 * t).expand(2, 4)
        backend.set_object_support(
            ObjectTarget(pos, quat, vel, torch.tensor([[0, 0, 0.5]] * 2)), torch.tensor([1.0, 0.0])
        )
        backend.step()
        errors.append(float((ten.obj_pos[0].double() - pos[0]).norm()))
    assert max(errors[30:]) < 0.005  # within 5 mm of a target moving at 0.31 m/s
    assert float(quat_angle(ten.obj_quat[:1].double(), quat)[0]) < np.deg2rad(2)
    assert float(ten.obj_pos[1, 2]) < 0.3 - 0.5 * 9.81 * 1.9**2 * 0.9  # beta = 0: free fall


@pytest.mark.parametrize(
    "cfg",
    [
        SupportConfig(),
        SupportConfig.paper(),
        SupportConfig(max_force=50.0, rot_scale=0.5),
        SupportConfig(implicit=True, gravity_compensation=False),
    ],
)
def test_the_cpu_backends_numpy_wrench_is_the_torch_formula(cfg: SupportConfig) -> None:
    """`support_wrench_numpy` (what the CPU backend evaluates each substep) equals `support_wrench`
    on random states, targets, betas (0 included) and a rotated principal frame."""
    from unibyd.sim.support_numpy import support_wrench_numpy

    rng = np.random.default_rng(0)
    n = 33
    unit = lambda: (q := rng.normal(size=(n, 4))) / np.linalg.norm(q, axis=1, keepdims=True)
    arrays = [rng.normal(size=(n, 3)), unit(), rng.normal(size=(n, 3)), rng.normal(size=(n, 3)),
              rng.normal(size=(n, 3)), unit(), rng.normal(size=(n, 3)), rng.normal(size=(n, 3))]  # fmt: skip
    arrays[5][0] = arrays[1][0]  # on target: the rotation vector's small-angle branch
    beta = rng.uniform(size=n)
    beta[1] = 0.0
    iquat = np.array([np.cos(0.3), 0.0, np.sin(0.3), 0.0])
    inertia = ObjectInertia(0.3, np.array([1e-3, 2e-3, 5e-4]), iquat)
    dt = 0.004
    p, q, v, w, tp, tq, tv, tw = arrays
    t = [torch.from_numpy(a) for a in arrays]
    ref = support_wrench(torch.from_numpy(beta), t[0], t[1], t[2], t[3], t[4], t[5], t[6], t[7], inertia, cfg, 9.81, dt)
    got = support_wrench_numpy(beta, p, q, v, w, tp, tq, tv, tw, inertia, cfg, 9.81, dt)
    np.testing.assert_allclose(got, ref.numpy(), rtol=1e-12, atol=1e-12)
    assert not got[1].any()  # beta = 0: no wrench
