"""How long does an expert's own grasp hold, from every K-th frame? The Retarget replay (the expert's
actions, no support, the evaluation's fixed 3 cm / 30 deg test, unperturbed) started in the expert's
state at frames 0, K, 2K, ... (`rl.evaluate.from_frames`, what `unibyd eval --from-frames` reports
beside a policy), per GRAB sequence x hand, optionally after the grasp refinement
(`retarget.refine`) with a chosen wrist translation range: the median steps lasted, the steps from
frame 0, and the starts that reach the window's end.

usage: python benchmarks/expert_hold.py [--seqs cubesmall_lift] [--hands barrett] [--every 10]
    [--refine-trans 0.01 0.03] [--ik '{"hinge_lever": null, "smooth_weight": 10}'] [--choose-starts home]
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

warnings.filterwarnings("ignore")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from retarget_speed import add_expert_args, experts_of  # noqa: E402


def main() -> None:
    from unibyd.mdp.env import TaskVecEnv
    from unibyd.mdp.task import Task
    from unibyd.retarget.refine import RefineConfig, refine_expert
    from unibyd.rl.evaluate import from_frames
    from unibyd.sim.table import table_of

    ap = argparse.ArgumentParser()
    add_expert_args(ap)
    ap.add_argument("--every", type=int, default=10, help="start every this many frames")
    what = "also refine the held segments with this wrist range [m] (RefineConfig.trans), one row each"
    ap.add_argument("--refine-trans", nargs="*", type=float, default=[], help=what)
    args = ap.parse_args()
    print(f"{'sequence':16s} {'hand':8s} {'expert':18s} {'median':>6s} {'from 0':>6s} {'to the end':>10s} {'[s]':>5s}")
    for seq, name, hand, prepared, shape, expert, _ in experts_of(args):
        table = table_of(prepared, shape)
        for trans in [None, *args.refine_trans]:
            t0 = time.perf_counter()
            label = "as retargeted"
            if trans is not None:
                expert_now, _ = refine_expert(expert, {"right": hand}, shape, table, RefineConfig(trans=trans))
                label = f"refined, ±{100 * trans:g} cm"
            else:
                expert_now = expert
            task = Task.build(f"{seq}/{name}", {"right": hand}, expert_now, shape, table)
            held = from_frames(None, lambda n, t=task: TaskVecEnv([t], n, nthread=1), args.every)
            reach = f"{int(held.successes.sum())} of {len(held.starts)}"
            print(f"{seq:16s} {name:8s} {label:18s} {int(np.median(held.lengths)):6d} {int(held.lengths[0]):6d} "
                  f"{reach:>10s} {time.perf_counter() - t0:5.0f}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
