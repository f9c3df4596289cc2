"""The task MDP on a retargeted demonstration: what the shadow engine achieves, what the policy alone
does with zero actions, and what the MDP costs on top of the simulation.

Task: GRAB `cubesmall_lift` with `--hand` (default shadow) when ../shared is present, else the
synthetic `lift` with the built-in parallel gripper.
  - beta = 1 (epoch 0: expert actions executed, full object support): first-episode success from
    every `--every`-th start frame;
  - beta = 0, zero actions, no support (the policy alone, untrained): the same start frames;
  - evaluation protocol (frame 0, policy alone, fixed PE/OE test), zero actions;
  - env steps/s of `TaskVecEnv.step` (observation, expert and executed actions, rewards, terminations,
    auto-reset) with the expert's actions, with and without support, and the share of its time spent
    in the backend's `step()` (the physics, timed inside the same run) versus the MDP's own code.
    Each auto-reset also runs one physics step for the reset envs' sensors (counted as MDP time); the
    resets per step are printed (without support the expert's actions drop the object).

usage: python benchmarks/task_env.py [--hand shadow] [--envs 64] [--steps 40] [--every 10]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
import warnings
from pathlib import Path

import torch

warnings.filterwarnings("ignore")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from retarget_speed import HANDS, SHARED  # noqa: E402


def _task(hand_name: str):
    from unibyd.hands.load import load_hand
    from unibyd.human.demo import load_demo
    from unibyd.human.prepare import prepare_demo
    from unibyd.human.synth.tasks import synthesize
    from unibyd.mdp.task import Task
    from unibyd.retarget.pipeline import RetargetConfig, default_cache_dir, retarget_demo
    from unibyd.sim.table import table_of

    grab = SHARED / "data" / "grab_s1" / "cubesmall_lift.npz"
    objects = [SHARED / "assets" / "objects"]
    if grab.exists():
        demo, hand, name = load_demo(grab), load_hand(str(SHARED / "assets" / "hands" / HANDS[hand_name])), grab.stem
    else:
        demo, hand, name = synthesize("lift", seed=0), load_hand("parallel_gripper"), "synthetic lift"
    expert, _ = retarget_demo(demo, {"right": hand}, RetargetConfig(), objects, cache_dir=default_cache_dir())
    prepared = prepare_demo(demo, fps=60.0, side="right", object_dirs=objects)
    shape = prepared.shape(objects)
    return Task.build(f"{name} / {hand.name}", {"right": hand}, expert, shape, table_of(prepared, shape))


def _first_episodes(env, starts, beta: float | None, evaluation: bool = False):
    from unibyd.mdp.curriculum import Curriculum, Schedule
    from unibyd.mdp.env import first_episodes

    env.schedule = Schedule.evaluation() if evaluation else dataclasses.replace(Curriculum().schedule(), beta=beta)
    env.reset() if evaluation else env.reset_at(starts)
    success, _, length = first_episodes(env)
    return success, length.float()


def main() -> None:
    from unibyd.mdp.curriculum import Curriculum
    from unibyd.mdp.env import TaskVecEnv

    ap = argparse.ArgumentParser()
    ap.add_argument("--hand", default="shadow")
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--every", type=int, default=10)
    args = ap.parse_args()
    task = _task(args.hand)
    print(f"task {task.name}: {task.num_frames} frames at {task.expert.fps:g} Hz")
    starts = torch.arange(0, task.num_frames - 5, args.every)
    env = TaskVecEnv([task], len(starts))
    for label, beta in (("beta = 1 (expert + support)", 1.0), ("beta = 0, zero actions", 0.0)):
        ok, length = _first_episodes(env, starts, beta)
        print(
            f"  {label:28s}: {int(ok.sum())}/{len(starts)} start frames succeed, mean episode {length.mean():.0f} steps"
        )
    ok, length = _first_episodes(TaskVecEnv([task], 2), None, None, evaluation=True)
    print(f"  {'evaluation, zero actions':28s}: {int(ok.sum())}/2 succeed, episodes of {length.tolist()} steps")
    env.close()

    n = args.envs
    env = TaskVecEnv([task], n)
    g = env.groups[0]
    physics = [0.0]
    backend_step = g.backend.step

    def timed_step():
        t = time.perf_counter()
        out = backend_step()
        physics[0] += time.perf_counter() - t
        return out

    g.backend.step = timed_step  # type: ignore[method-assign]
    print(f"\nsteps/s with {n} envs, {getattr(g.backend, 'nthread', '?')} threads (env steps = control steps x envs):")
    for label, beta in (("no support (beta = 0)", 0.0), ("support (beta = 1)", 1.0)):
        env.schedule = dataclasses.replace(Curriculum().schedule(), beta=beta)
        env.reset()
        ended: list[int] = []

        def step(ended=ended) -> None:
            ended.append(int(env.step(env.expert_action()).done.sum()))

        step()
        physics[0] = 0.0
        t = time.perf_counter()
        for _ in range(args.steps):
            step()
        total = time.perf_counter() - t
        print(
            f"  {label:22s}: TaskVecEnv.step {n * args.steps / total:7.0f}   of its time in backend.step "
            f"{physics[0] / total:4.0%}, in the MDP {1 - physics[0] / total:4.0%}   "
            f"({sum(ended[1:]) / args.steps:.1f} episode resets per step)"
        )
    env.close()


if __name__ == "__main__":
    main()
