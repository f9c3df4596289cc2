"""Can the curriculum start? The expert's own actions at `beta = 1` (full shadow-engine support, the
imitation phase's failure criteria: epoch 0 of the trainer) from every k-th start frame, per GRAB
sequence x hand.

Prints how many of those episodes succeed, their median length [steps], which criteria ended the
others, and how many (frame, fingertip) pairs the expert's own fingertip link puts within
`TerminationConfig.expert_link` of the object while neither the human's contact label nor the
fingertip point (within `expert_touch`) says it touches. `--strict-expert` switches the expert's link
and time window off (`expert_link = 0`, `expert_touch_window = 0`: the criteria before 2026-12-18).

usage: python benchmarks/expert_at_beta_one.py [--seqs cubesmall_lift ...] [--hands barrett ...]
    [--fps 30] [--every 10] [--ik '{"hinge_lever": null, "smooth_weight": 10}'] [--strict-expert]
    [--choose-starts home]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import warnings
from pathlib import Path

import torch

warnings.filterwarnings("ignore")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from retarget_speed import add_expert_args, experts_of  # noqa: E402


def main() -> None:
    from unibyd.mdp.curriculum import Curriculum
    from unibyd.mdp.env import EnvConfig, TaskVecEnv, first_episodes
    from unibyd.mdp.task import Task
    from unibyd.sim.table import table_of

    ap = argparse.ArgumentParser()
    add_expert_args(ap)
    ap.add_argument("--every", type=int, default=10, help="start frames this many apart")
    ap.add_argument("--strict-expert", action="store_true", help="expert_link = 0, expert_touch_window = 0")
    args = ap.parse_args()
    env_cfg = EnvConfig()
    if args.strict_expert:
        term = dataclasses.replace(env_cfg.termination, expert_link=0.0, expert_touch_window=0.0)
        env_cfg = dataclasses.replace(env_cfg, termination=term)
    term = env_cfg.termination
    print(f"{'sequence':16s} {'hand':8s} {'starts':>6s} {'success':>7s} {'median':>6s}  link-only pairs  ended on")
    for seq, name, hand, prepared, shape, expert, _ in experts_of(args):
        task = Task.build(f"{seq}/{name}", {"right": hand}, expert, shape, table_of(prepared, shape))
        h = task.targets.hands["right"]
        link_only = ~h.contacts & (h.tip_distance >= term.expert_touch) & (h.tiplink_distance < term.expert_link)
        starts = torch.arange(0, max(task.num_frames - 40, 1), args.every)
        env = TaskVecEnv([task], len(starts), env_cfg, nthread=1)
        env.schedule = Curriculum().schedule()
        env.reset_at(starts)
        why: dict[str, int] = {}
        success, _, length = first_episodes(env, max_steps=task.num_frames, failures=why)
        n = len(starts)
        ended = ", ".join(f"{k} {v}" for k, v in why.items() if v) or "-"
        print(
            f"{seq:16s} {name:8s} {n:6d} {int(success.sum()):7d} {int(length.median()):6d}  "
            f"{int(link_only.sum()):15d}  {ended}",
            flush=True,
        )


if __name__ == "__main__":
    main()
