"""How fragile is the expert's grasp? The evaluation (no support, from frame 0, the fixed 3 cm / 30 deg
test) with the expert's own actions plus Gaussian noise of `sigma` (in action units, each action in
[-1, 1]), per GRAB sequence x hand: the mean steps the episodes last. A policy imitates its expert
only to within some action error (the trainer logs it as `policy/expert_gap`); where the grasp
fails at that much noise, imitation alone will not hold the object.

usage: python benchmarks/expert_noise.py [--seqs cubesmall_lift ...] [--hands barrett ...] [--fps 30]
    [--sigmas 0 0.02 0.05 0.1] [--envs 16] [--ik '{"hinge_lever": null, "smooth_weight": 10}']
    [--choose-starts home] [--shaped] [--grip-force 5 20]

`--shaped`: each sigma scales the policy's initial exploration std (`mdp.actions.exploration_std`:
wrist 0.05 / 0.03, fingers 0.1) instead of one sigma for every action, so sigma 1 is the noise a
training episode sees. `--grip-force`: `GripConfig.force` [N] of the expert's actions, one row each.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import torch

warnings.filterwarnings("ignore")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from retarget_speed import add_expert_args, experts_of  # noqa: E402


def main() -> None:
    from unibyd.mdp.actions import ActionConfig, exploration_std
    from unibyd.mdp.task import Task
    from unibyd.sim.grip import GripConfig
    from unibyd.sim.table import table_of

    ap = argparse.ArgumentParser()
    add_expert_args(ap)
    ap.add_argument("--sigmas", nargs="+", type=float, default=[0.0, 0.02, 0.05, 0.1])
    ap.add_argument("--envs", type=int, default=16, help="episodes per sigma")
    ap.add_argument("--shaped", action="store_true", help="sigma scales the exploration std per action")
    ap.add_argument("--grip-force", nargs="+", type=float, default=[GripConfig().force])
    args = ap.parse_args()
    scale = exploration_std(ActionConfig()) if args.shaped else torch.ones(())
    head = " ".join(f"{'sigma ' + str(s):>11s}" for s in args.sigmas)
    print(f"{'sequence':16s} {'hand':8s} {'grip [N]':>8s} " + head + "  [steps]")
    for seq, name, hand, prepared, shape, expert, _ in experts_of(args):
        for force in args.grip_force:
            grip = GripConfig(force=force)
            task = Task.build(f"{seq}/{name}", {"right": hand}, expert, shape, table_of(prepared, shape), grip=grip)
            cells = [f"{_lasted(task, sigma * scale, args.envs):11.0f}" for sigma in args.sigmas]
            print(f"{seq:16s} {name:8s} {force:8.1f} " + " ".join(cells), flush=True)


def _lasted(task, sigma: torch.Tensor, n: int) -> float:
    """Mean steps `n` evaluation episodes from frame 0 last with the expert's actions + N(0, sigma)."""
    from unibyd.mdp.curriculum import Schedule
    from unibyd.mdp.env import TaskVecEnv

    env = TaskVecEnv([task], n, nthread=1)
    env.schedule = Schedule.evaluation()
    env.reset()
    gen = torch.Generator().manual_seed(0)
    alive, lasted = torch.ones(n, dtype=torch.bool), torch.zeros(n)
    for _ in range(task.num_frames):
        noise = sigma * torch.randn(n, env.action_size, generator=gen)
        out = env.step((env.expert_action() + noise).clamp(-1.0, 1.0))
        lasted += alive.float()
        alive &= ~out.done
        if not alive.any():
            break
    return float(lasted.mean())


if __name__ == "__main__":
    main()
