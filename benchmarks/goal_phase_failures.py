"""What ends a trained policy's episodes under the goal phase's *training* failure tests (`beta` 0,
the imitation phase's tests off, the contact count on, the tightening scale of the checkpoint's
epoch): the training success rate that drives the paper's reward annealing, measured apart from
exploration. For a run folder, 64 episodes each from frame 0 and from training's random start
frames, with greedy and with sampled actions; prints the success rate, the median episode length
[steps] and how many episodes each failure test ended. `--lifted D` sets
`TerminationConfig.contact_lifted` (the contact count only where the expert's object is `D` [m] up).

usage: python benchmarks/goal_phase_failures.py RUN [--checkpoint best|last] [--lifted 0.01] [--envs 64]
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
from pathlib import Path

import torch

from unibyd.mdp.curriculum import Schedule, tighten_scale
from unibyd.mdp.env import StepResult, TaskVecEnv
from unibyd.rl.evaluate import first_episodes_of
from unibyd.rl.load import load_run
from unibyd.rl.networks import ActorCritic


def episodes(model: ActorCritic, env: TaskVecEnv, frame0: bool, greedy: bool) -> tuple[float, int, dict[str, int]]:
    """(success rate, median length [steps], failure test -> episodes it ended) of each env's first episode."""
    obs = env.reset_at(torch.zeros(env.num_envs, dtype=torch.long)) if frame0 else env.reset()
    ended_on: collections.Counter[str] = collections.Counter()

    def count(out: StepResult, alive: torch.Tensor) -> None:
        for name, hit in out.failures.items():
            ended_on[name] += int((hit & out.done & alive).sum())

    with torch.no_grad():
        ok, length = first_episodes_of(model, env, obs, count, deterministic=greedy)
    return float(ok.float().mean()), int(length.median()), {k: v for k, v in ended_on.items() if v}


def main() -> None:
    p = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    p.add_argument("run", type=Path)
    p.add_argument("--checkpoint", choices=("best", "last"), default="best")
    p.add_argument("--lifted", type=float, default=0.0, help="TerminationConfig.contact_lifted [m]")
    p.add_argument("--envs", type=int, default=64)
    args = p.parse_args()
    run = load_run(args.run, args.checkpoint)
    c = run.cfg.curriculum
    term = dataclasses.replace(run.cfg.env.termination, contact_lifted=args.lifted)
    env_cfg = dataclasses.replace(run.cfg.env, termination=term)
    scale = tighten_scale(run.epoch * c.horizon, c.t_tighten, c.s_final)
    schedule = Schedule(beta=0.0, w_imi=1.0, w_goal=c.w_goal_min, scale=scale, strict=False, entropy=0.0, training=True)
    print(f"{args.run}: checkpoint of epoch {run.epoch}, S = {scale:.3f}, contact_lifted {args.lifted} m")
    torch.manual_seed(0)
    for frame0 in (True, False):
        for greedy in (True, False):
            env = TaskVecEnv(run.tasks[:1], args.envs, env_cfg, nthread=1)
            env.schedule = schedule
            sr, median, ended_on = episodes(run.model, env, frame0, greedy)
            env.close()
            starts, acts = "frame 0" if frame0 else "training's starts", "greedy" if greedy else "sampled"
            print(f"{starts:18s} {acts:8s} success {sr:5.0%}  median length {median:4d}  ended on {ended_on}")


if __name__ == "__main__":
    main()
