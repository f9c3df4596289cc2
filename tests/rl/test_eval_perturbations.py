"""The evaluation's trials differ as a real robot's would, within the 3 cm / 30 deg test: bounded
start offsets inside the joints' ranges, a weight change that the physics feels, observation noise
that it does not, a one-step control delay; and the test, validation and periodic streams share no
trial."""

from __future__ import annotations

import numpy as np
import torch

from unibyd.mdp.curriculum import Schedule
from unibyd.mdp.env import TaskVecEnv
from unibyd.mdp.task import Task
from unibyd.rl.evaluate import (
    STREAMS,
    EvalConfig,
    evaluate,
    first_episodes_of,
    perturbations,
    start_trials,
    trial_seed,
)
from unibyd.sim.quat import quat_angle


def test_streams_and_seeds_give_disjoint_trials() -> None:
    seeds = {s: {trial_seed(EvalConfig(seed=k, stream=s), t) for k in range(3) for t in range(1000)} for s in STREAMS}
    assert all(len(v) == 3000 for v in seeds.values())
    assert not (seeds["test"] & seeds["validation"]) and not (seeds["test"] & seeds["periodic"])


def test_start_offsets_are_bounded_and_inside_the_joint_ranges(lift_gripper: Task) -> None:
    env = TaskVecEnv([lift_gripper], 1, nthread=1)
    cfg = EvalConfig()
    pert = perturbations(env, cfg, 0, 400)
    g, scene = env.groups[0], lift_gripper.scene
    lay = g.backend.state_layout
    q0, q = g.e.states[0, lay.qpos], pert.states[:, lay.qpos]
    a = scene.object_qpos
    shift = (q[:, a : a + 2] - q0[a : a + 2]).abs()
    assert float(shift.max()) <= cfg.object_shift + 1e-12 and float(shift.max()) > 0.8 * cfg.object_shift
    turn = quat_angle(q[:, a + 3 : a + 7].float(), q0[a + 3 : a + 7].float().expand(400, 4))
    assert float(turn.max()) <= cfg.object_yaw + 1e-4
    adr = torch.as_tensor(scene.hand_qpos["right"])
    wrist = q[:, adr[:3]] - q0[adr[:3]]
    assert abs(float(wrist.std()) - cfg.wrist_shift) < 0.15 * cfg.wrist_shift
    m = scene.model
    for i in adr[6:].tolist():
        j = int(np.flatnonzero(m.jnt_qposadr == i)[0])
        if m.jnt_limited[j]:
            assert (
                float(q[:, i].min()) >= m.jnt_range[j, 0] - 1e-12 and float(q[:, i].max()) <= m.jnt_range[j, 1] + 1e-12
            )
    assert abs(float(pert.weight.mean()) - 1.0) < 0.03 and float((pert.weight - 1).abs().max()) <= cfg.mass_range
    assert abs(float(pert.delayed.float().mean()) - cfg.delay_share) < 0.08
    again = perturbations(env, cfg, 100, 50)  # a trial depends on its index only, not on its batch
    assert torch.equal(again.states, pert.states[100:150]) and torch.equal(again.weight, pert.weight[100:150])
    nominal = perturbations(env, EvalConfig.nominal(5), 0, 5)
    assert torch.equal(nominal.states, g.e.states[0].expand(5, -1)) and nominal.noise is None


def test_the_weight_change_moves_the_physics_and_observation_noise_does_not(lift_gripper: Task) -> None:
    """The expert's actions from frame 0 with the weight x 1.2 / x 0.8 (only): the object's path
    differs; with observation noise only, the physics is the nominal's step for step while the
    observations differ."""

    def run(cfg: EvalConfig, n: int = 2):
        env = TaskVecEnv([lift_gripper], n, nthread=1)
        g = env.groups[0]
        obs = [start_trials(env, cfg, 0, n)[0]]
        z = []
        for _ in range(30):
            out = env.step(env.expert_action())
            z.append(g.backend.tensors.obj_pos[:, 2].clone())
            obs.append(out.obs)
        return torch.stack(z), torch.stack(obs)

    nominal_z, nominal_obs = run(EvalConfig.nominal(2))
    heavy_z, _ = run(EvalConfig.nominal(2, mass_range=0.2))
    assert (heavy_z - nominal_z).abs().max() > 1e-4
    noisy_z, noisy_obs = run(EvalConfig.nominal(2, obs_object_noise=0.002, obs_joint_noise=0.005))
    assert torch.equal(noisy_z, nominal_z)  # the expert's actions do not read the observation
    assert (noisy_obs - nominal_obs).abs().max() > 1e-4


def test_a_delayed_trial_executes_the_previous_steps_action(lift_gripper: Task) -> None:
    env = TaskVecEnv([lift_gripper], 2, nthread=1)
    env.schedule = Schedule.evaluation()
    obs = env.reset_at(torch.zeros(2, dtype=torch.long))
    asked: list[torch.Tensor] = []  # what the "policy" (the expert's actions) asks for, each step
    sent: list[torch.Tensor] = []  # what reaches the hands
    ask, step = env.expert_action, env.step

    def spy_ask() -> torch.Tensor:
        asked.append(ask().clone())
        return asked[-1]

    def spy_step(action: torch.Tensor):
        sent.append(action.clone())
        return step(action)

    env.expert_action, env.step = spy_ask, spy_step  # type: ignore[method-assign]
    first_episodes_of(None, env, obs, delayed=torch.tensor([False, True]))
    assert len(sent) > 5
    assert all(torch.equal(s[0], a[0]) for s, a in zip(sent, asked, strict=True))  # env 0: at once
    assert torch.equal(sent[0][1], asked[0][1])  # env 1: the first step's action at once, then one step late
    assert all(torch.equal(sent[i][1], asked[i - 1][1]) for i in range(1, len(sent)))
    assert not torch.equal(sent[3][1], asked[3][1])


def test_evaluation_of_the_expert_degrades_under_the_default_perturbations(lift_gripper: Task) -> None:
    factory = lambda n: TaskVecEnv([lift_gripper], n, nthread=1)
    nominal = evaluate(None, factory, EvalConfig.nominal(8))
    assert nominal.successes.all() == nominal.successes[0]  # every nominal trial is the same episode
    assert len(set(nominal.lengths.tolist())) == 1
    perturbed = evaluate(None, factory, EvalConfig(trials=8))
    assert len(set(perturbed.lengths.tolist())) > 1 or perturbed.metrics.pe_cm != nominal.metrics.pe_cm
