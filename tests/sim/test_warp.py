"""The MuJoCo Warp backend against the CPU backend, on the CPU (Warp compiles its kernels for the
host): the same model, states and controls give the same trajectories within float32 tolerances —
a hand alone, the gripper squeezing and lifting a box, the Shadow hand holding a GRAB cube — and the
backend contract holds (reset tensors, state round trip, divergence resets, object support)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

pytest.importorskip("mujoco_warp")
pytest.importorskip("warp")


from tests.mdp.conftest import grab_shadow_lift, lift_gripper  # noqa: F401  (fixtures)
from tests.rl.conftest import TINY_ARGS, lift_file  # noqa: F401  (lift_file: a fixture)
from tests.sim.conftest import grip_state
from unibyd.hands.spec import HandModel
from unibyd.mdp.actions import ActionConfig, ActionSpace
from unibyd.mdp.task import Task
from unibyd.sim.backend import Backend, make_backend
from unibyd.sim.cpu import CpuBackend
from unibyd.sim.physics import PhysicsConfig
from unibyd.sim.scene import Scene, build_scene
from unibyd.sim.state import default_state, hand_actuators
from unibyd.sim.support import ObjectTarget


def pair(scene: Scene, states: torch.Tensor) -> tuple[CpuBackend, Backend]:
    n = len(states)
    cpu, warp = CpuBackend(scene, n, nthread=1), make_backend(scene, n, "warp")
    cpu.reset(torch.arange(n), states)
    warp.reset(torch.arange(n), states)
    return cpu, warp


def run(cpu: Backend, warp: Backend, controls) -> dict[str, float]:
    """Step both with the same controls; the largest differences seen (qpos, object position, tips)."""
    lay = cpu.state_layout
    worst = {"qpos": 0.0, "obj": 0.0, "tips": 0.0}
    for u in controls:
        cpu.set_ctrl(u)
        warp.set_ctrl(u)
        cpu.step()
        warp.step()
        a, b = cpu.get_state(), warp.get_state()
        worst["qpos"] = max(worst["qpos"], float((a[:, lay.qpos] - b[:, lay.qpos]).abs().max()))
        worst["obj"] = max(worst["obj"], float((cpu.tensors.obj_pos - warp.tensors.obj_pos).abs().max()))
        tips = [
            (cpu.tensors.hands[s].fingertip_pos - warp.tensors.hands[s].fingertip_pos).abs().max()
            for s in cpu.tensors.hands
        ]
        worst["tips"] = max(worst["tips"], float(max(tips)))
    print({k: f"{v:.2e}" for k, v in worst.items()})
    return worst


def test_a_hand_alone_follows_the_cpu_trajectory(gripper: HandModel) -> None:
    scene = build_scene({"right": gripper}, None, None, (0.0, 0.0, 0.0), physics=PhysicsConfig())
    n, model = 3, scene.model
    states = torch.as_tensor(np.tile(default_state(model), (n, 1)))
    cpu, warp = pair(scene, states)
    lo, hi = model.actuator_ctrlrange.T
    phase = np.arange(n)[:, None] * 0.5 + np.arange(model.nu)
    controls = [torch.as_tensor((lo + hi) / 2 + (hi - lo) / 4 * np.sin(0.3 * k + phase), dtype=torch.float32)
                for k in range(30)]  # fmt: skip
    worst = run(cpu, warp, controls)
    assert worst["qpos"] < 1e-6 and worst["tips"] < 1e-6  # measured: 9e-9, 1e-8
    np.testing.assert_allclose(warp.get_state()[:, 0], cpu.get_state()[:, 0], rtol=1e-6)  # the clock


def squeeze_and_lift(scene: Scene, q: np.ndarray, n: int = 2, steps: int = 30) -> list[torch.Tensor]:
    """(n, nu) targets per control step: the gripper at its grasp pose `q` closes its jaws and rises
    3 mm a step."""
    hand, ids = scene.hands["right"], hand_actuators(scene)["right"]
    base = torch.as_tensor(hand.ctrl_for(q), dtype=torch.float32)
    controls = []
    for k in range(steps):
        u = torch.zeros((n, scene.model.nu))
        target = base.clone()
        target[hand.finger_actuators] = 0.0  # close the jaws on the box
        target[2] += 0.003 * k  # and lift
        u[:, ids] = target
        controls.append(u)
    return controls


def test_the_gripper_squeezing_and_lifting_a_box(scene: Scene) -> None:
    state, q = grip_state(scene, 0.015)
    cpu, warp = pair(scene, torch.as_tensor(np.stack([state] * 2)))
    worst = run(cpu, warp, squeeze_and_lift(scene, q))
    assert float(cpu.tensors.hands["right"].fingertip_contacts.min()) > 0  # both jaws on the box
    assert float(cpu.tensors.obj_pos[0, 2]) > 0.02 + 0.03  # lifted
    assert worst["qpos"] < 2e-4 and worst["obj"] < 2e-5  # measured: 3.9e-5, 1.1e-6


def test_buffers_too_small_for_the_grasp_grow_and_the_step_is_rerun(scene: Scene) -> None:
    """Room for 2 contacts and 4 constraint rows per world: the squeeze overflows both. The backend
    warns, doubles what overflowed and reruns the step, so the trajectory is the one the default
    buffers give. (With the overflow flags ignored, MuJoCo Warp drops the jaws' contacts and the box
    falls through them: 1.3 m below the CPU run's after 30 steps, measured.)"""
    from unibyd.sim.warp import WarpBackend

    state, q = grip_state(scene, 0.015)
    states = torch.as_tensor(np.stack([state] * 2))
    cpu = CpuBackend(scene, 2, nthread=1)
    cpu.reset(torch.arange(2), states)
    with pytest.warns(UserWarning, match=r"overflowed in 2 of 2 worlds .* rerunning with"):
        warp = WarpBackend(scene, 2, nconmax=2, njmax=4)
        warp.reset(torch.arange(2), states)
        worst = run(cpu, warp, squeeze_and_lift(scene, q))
    assert warp.nconmax > 2 and warp.njmax > 4
    assert float(cpu.tensors.obj_pos[0, 2]) > 0.02 + 0.03  # lifted
    assert worst["qpos"] < 2e-4 and worst["obj"] < 2e-5  # as with the default buffers
    assert warp.diverged_count == 0


def test_a_friction_change_reaches_every_warp_world(scene: Scene) -> None:
    """`set_geom_friction` on every geom at 1 % of its friction (a contact takes the larger of its two
    geoms' frictions, so the box's alone would not do): the squeezed box slips out of the rising jaws,
    in both backends alike. Warp changes its own copy of the model; the scene's keeps its values."""
    state, q = grip_state(scene, 0.015)
    cpu, warp = pair(scene, torch.as_tensor(np.stack([state] * 2)))
    geoms = np.arange(scene.model.ngeom)
    built = scene.model.geom_friction.copy()
    warp.set_geom_friction(geoms, 0.01 * built)
    np.testing.assert_array_equal(scene.model.geom_friction[geoms], built)
    np.testing.assert_array_equal(warp.geom_friction(geoms), 0.01 * built)
    cpu.set_geom_friction(geoms, 0.01 * built)
    try:
        run(cpu, warp, squeeze_and_lift(scene, q))
    finally:
        cpu.set_geom_friction(geoms, built)  # the scene is shared with the other tests
    for b in (cpu, warp):  # left on the table (at full friction both lift it to 10 cm)
        assert float(b.tensors.obj_pos[:, 2].max()) < 0.02 + 0.01
    # where it slides to is chaotic (the jaws squeeze a frictionless box out): no trajectory tolerance


def test_the_shadow_hand_holding_a_grab_cube(grab_shadow_lift: Task) -> None:  # noqa: F811  (fixture)
    task = grab_shadow_lift
    e = task.targets
    frames = torch.tensor([250, 300, 350])
    cpu, warp = pair(task.scene, e.states[frames])
    actions = ActionSpace(task.scene, ActionConfig(), e.dt)
    controls = []
    for k in range(1, 11):
        f = frames + k
        wq = {s: h.wrist_qpos[f - 1] for s, h in e.hands.items()}
        a = actions.encode({s: h.wrist_qpos[f] for s, h in e.hands.items()},
                           {s: h.finger_ctrl[f] for s, h in e.hands.items()}, wq)  # fmt: skip
        controls.append(actions.decode(a, wq))
    worst = run(cpu, warp, controls)
    assert float(cpu.tensors.hands["right"].object_contacts.min()) > 0  # in contact throughout
    # measured: 0.40 mm, 0.84 mm (MuJoCo Warp 4.2); 0.65 mm, 3.0 mm before the backend gave the rows
    # that MuJoCo Warp's default njmax (64) could not hold a larger buffer
    assert worst["obj"] < 1e-3 and worst["tips"] < 2e-3


def test_backend_contract(scene: Scene) -> None:
    state, q = grip_state(scene, 0.03, lift=0.05)  # jaws wide open around the box, in the air
    cpu, warp = pair(scene, torch.as_tensor(np.stack([state] * 2)))
    np.testing.assert_allclose(warp.get_state().numpy(), np.stack([state] * 2), rtol=1e-6, atol=1e-7)
    for field in ("obj_pos", "obj_quat"):
        np.testing.assert_allclose(getattr(warp.tensors, field), getattr(cpu.tensors, field), atol=1e-6)
    np.testing.assert_allclose(warp.tensors.hands["right"].fingertip_pos, cpu.tensors.hands["right"].fingertip_pos,
                               atol=1e-6)  # fmt: skip
    # object support pulls the box towards a target 3 cm higher, the hand holding still, in both alike
    target = ObjectTarget(torch.tensor([[0.0, 0.0, 0.1]] * 2), torch.tensor([[1.0, 0, 0, 0]] * 2),
                          torch.zeros(2, 3), torch.zeros(2, 3))  # fmt: skip
    for b in (cpu, warp):
        b.set_object_support(target, 1.0)
    hold = torch.zeros((2, scene.model.nu))
    hold[:, hand_actuators(scene)["right"]] = torch.as_tensor(scene.hands["right"].ctrl_for(q), dtype=torch.float32)
    worst = run(cpu, warp, [hold] * 10)
    assert float(cpu.tensors.obj_pos[0, 2]) > 0.07 + 0.01  # the support lifted it
    assert worst["obj"] < 1e-4
    # an env sent flying is reset to its reset state and counted; the other goes on
    push = torch.zeros((2, 6))
    push[1, :3] = 1e12
    warp.set_object_wrench(push)
    assert warp.step().tolist() == [False, True] and warp.diverged_count == 1
    after = warp.get_state()
    assert torch.isfinite(after).all() and float(after[1, 0]) < float(after[0, 0])  # env 1 restarted


def test_the_task_env_runs_on_warp_unchanged(lift_gripper: Task) -> None:  # noqa: F811  (fixture)
    """`TaskVecEnv(..., sim="warp")`: the MDP above the backend is the same code; the expert's actions
    give the CPU run's observations and rewards within float32 tolerances."""
    from unibyd.mdp.curriculum import Schedule
    from unibyd.mdp.env import TaskVecEnv

    frames = torch.tensor([10, 40])
    envs = [TaskVecEnv([lift_gripper], 2, sim=sim, nthread=1) for sim in ("cpu", "warp")]
    obs = [env.reset_at(frames) for env in envs]
    assert (obs[0] - obs[1]).abs().max() < 1e-4
    for _ in range(5):
        outs = []
        for env in envs:
            env.schedule = Schedule.evaluation()
            outs.append(env.step(env.expert_action()))
        assert torch.equal(outs[0].done, outs[1].done)
        assert (outs[0].obs - outs[1].obs).abs().max() < 5e-2
        assert (outs[0].reward - outs[1].reward).abs().max() < 5e-2 * outs[0].reward.abs().max()


def test_the_friction_curriculum_runs_on_warp(lift_gripper: Task) -> None:  # noqa: F811  (fixture)
    """ManipTrans's friction curriculum with `sim="warp"`: each env's backend simulates the friction
    its own schedule asks for (a training env at 3x, an evaluation env on the same task at 1x), and the
    scene's model keeps its built values."""
    import dataclasses

    from unibyd.mdp.curriculum import Curriculum, Schedule
    from unibyd.mdp.env import TaskVecEnv

    model, geoms = lift_gripper.scene.model, lift_gripper.scene.object_geoms
    built = model.geom_friction[geoms].copy()
    train, evaluate = (TaskVecEnv([lift_gripper], 1, sim="warp", nthread=1) for _ in range(2))
    friction = lambda env: env.groups[0].backend.geom_friction(geoms)
    for env in (train, evaluate):
        env.reset()
    train.schedule = dataclasses.replace(Curriculum().schedule(), friction=3.0)
    evaluate.schedule = Schedule.evaluation()
    for env in (train, evaluate):
        env.step(env.expert_action())
    np.testing.assert_allclose(friction(train), 3.0 * built)
    np.testing.assert_allclose(friction(evaluate), built)
    np.testing.assert_array_equal(model.geom_friction[geoms], built)
    train.schedule = dataclasses.replace(train.schedule, friction=1.0)
    train.step(train.expert_action())
    np.testing.assert_allclose(friction(train), built)


def test_eval_on_the_other_backend(lift_file, tmp_path) -> None:  # noqa: F811  (fixture)
    """`unibyd eval --sim warp` on a run trained on the CPU backend (a sim-to-sim check): the same
    perturbed trials in MuJoCo Warp, recorded as such, end at the same steps as the CPU's (this tiny
    policy fails them all, at 17.5 % of the window) with the same errors."""
    import json

    from unibyd.cli import main

    run = tmp_path / "run"
    main(["train", "--demo", str(lift_file), "--hand", "parallel_gripper", "--fps", "30", "--run", str(run),
          "--quiet", *TINY_ARGS, "--train.max-epochs", "2", "--train.eval-every", "0"])  # fmt: skip
    results = {}
    for sim in ("cpu", "warp"):
        main(["eval", "--run", str(run), "--trials", "3", "--sim", sim])
        results[sim] = json.loads((run / "eval.json").read_text())
    cpu, warp = results["cpu"], results["warp"]
    print({k: (cpu[k], warp[k]) for k in ("SR", "PE_cm", "OE_deg", "lasted")})
    assert (cpu["sim"], warp["sim"]) == ("cpu", "warp")
    assert warp["SR"] == cpu["SR"] and warp["lasted"] == pytest.approx(cpu["lasted"])
    assert warp["PE_cm"] == pytest.approx(cpu["PE_cm"], rel=0.05)
    assert warp["OE_deg"] == pytest.approx(cpu["OE_deg"], rel=0.05)
