"""Where does an expert's grasp fail: the closure or the placement? The evaluation (no support, the
fixed 3 cm / 30 deg test) started in the expert's state at chosen frames, with the expert's own
actions plus a constant offset: the wrist held `dz` [m] lower or higher (world z; the relative wrist
action gets `dz / (wrist_speed dt)`, so each step's target is the expert's next wrist pose + dz) and
the chosen finger actions (`--fingers`, a regular expression on the actuator names) moved by
`squeeze` (action units, each action in [-1, 1]). Prints the steps each start lasts and the frame it
failed at, and the median over the starts of each offset; one batch of envs for the whole grid.
`--every K` starts at frames 0, K, 2K, ... instead of `--starts` (with `--dz 0 --squeeze 0`: the
expert's own hold along the demonstration, what `unibyd eval --from-frames` shows beside a policy);
`--refine-trans` repeats it on the expert after the grasp refinement (`retarget.refine`) with that
wrist translation range.

usage: python benchmarks/expert_offsets.py [--seqs cubesmall_lift] [--hands barrett] [--starts 100 140 150]
    [--every 10] [--dz 0 -0.01 -0.02] [--squeeze 0 0.5] [--fingers 'med|dist'] [--refine-trans 0.01 0.03]
    [--quiet] [--ik '{"hinge_lever": null, "smooth_weight": 10}'] [--choose-starts home]
"""

from __future__ import annotations

import argparse
import itertools
import re
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import torch

warnings.filterwarnings("ignore")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from retarget_speed import add_expert_args, experts_of  # noqa: E402


def main() -> None:
    from unibyd.mdp.task import Task
    from unibyd.retarget.refine import RefineConfig, refine_expert
    from unibyd.sim.table import table_of

    ap = argparse.ArgumentParser()
    add_expert_args(ap)
    ap.add_argument("--starts", nargs="+", type=int, default=[0, 100, 140, 150])
    ap.add_argument("--every", type=int, default=0, help="start at every this many frames (0: --starts)")
    ap.add_argument("--dz", nargs="+", type=float, default=[0.0, -0.01, -0.02, -0.03])
    ap.add_argument("--squeeze", nargs="+", type=float, default=[0.0, 0.5])
    ap.add_argument("--fingers", default=".", help="regular expression: the finger actuators squeezed")
    what = "also the expert refined with this wrist range [m] (RefineConfig.trans), one block each"
    ap.add_argument("--refine-trans", nargs="*", type=float, default=[], help=what)
    ap.add_argument("--quiet", action="store_true", help="only the median over the starts of each offset")
    args = ap.parse_args()
    for seq, name, hand, prepared, shape, expert, _ in experts_of(args):
        table = table_of(prepared, shape)
        for trans in [None, *args.refine_trans]:
            t0 = time.perf_counter()
            now = expert
            if trans is not None:
                now, _ = refine_expert(expert, {"right": hand}, shape, table, RefineConfig(trans=trans))
            label = "as retargeted" if trans is None else f"refined at ±{100 * trans:g} cm"
            print(f"{seq} / {name}, expert {label}:")
            _offsets(Task.build(f"{seq}/{name}", {"right": hand}, now, shape, table), args)
            print(f"  ({time.perf_counter() - t0:.0f} s)", flush=True)


def _offsets(task, args: argparse.Namespace) -> None:
    """Run the grid of (start, dz, squeeze) on `task` in one batch of envs and print it."""
    from unibyd.mdp.actions import WRIST, ActionConfig
    from unibyd.mdp.curriculum import Schedule
    from unibyd.mdp.env import TaskVecEnv

    starts = range(0, task.num_frames - 1, args.every) if args.every > 0 else args.starts
    grid = list(itertools.product(starts, args.dz, args.squeeze))
    env = TaskVecEnv([task], len(grid), nthread=1)
    model = env.groups[0].task.scene.model
    fingers = [model.actuator(i).name for i in range(model.nu) if "wrist" not in model.actuator(i).name]
    chosen = [k for k, a in enumerate(fingers) if re.search(args.fingers, a)]
    offset = torch.zeros(len(grid), env.action_size)
    step = ActionConfig().wrist_speed / task.expert.fps  # [m] of a full wrist action per step
    for i, (_, dz, squeeze) in enumerate(grid):
        offset[i, 2] = dz / step
        offset[i, [WRIST + k for k in chosen]] = squeeze
    env.schedule = Schedule.evaluation()
    env.reset_at(torch.tensor([s for s, _, _ in grid]))
    alive, lasted = torch.ones(len(grid), dtype=torch.bool), torch.zeros(len(grid), dtype=torch.long)
    while alive.any():
        out = env.step((env.expert_action() + offset).clamp(-1.0, 1.0))
        lasted += alive.long()
        alive &= ~out.done
    env.close()
    if not args.quiet:
        print(f"  {'start':>5s} {'dz [cm]':>7s} {'squeeze':>7s} {'lasted':>6s} {'failed at':>9s}")
        for (start, dz, squeeze), n in zip(grid, lasted.tolist(), strict=True):
            failed = "—" if start + n >= task.num_frames - 1 else str(start + n)
            print(f"  {start:5d} {100 * dz:7.1f} {squeeze:7.2f} {n:6d} {failed:>9s}")
    for dz, squeeze in itertools.product(args.dz, args.squeeze):
        mine = [(s, n) for (s, z, q), n in zip(grid, lasted.tolist(), strict=True) if (z, q) == (dz, squeeze)]
        ends = sum(s + n >= task.num_frames - 1 for s, n in mine)
        print(f"  dz {100 * dz:.1f} cm, squeeze {squeeze:.2f}: median {int(np.median([n for _, n in mine]))} steps "
              f"over {len(mine)} starts, {ends} reach the window's end")  # fmt: skip
    print(f"  squeezed: {', '.join(fingers[k] for k in chosen)}")


if __name__ == "__main__":
    main()
