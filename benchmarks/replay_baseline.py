"""The Retarget baseline (physics replay, no support) and the full-support replay on GRAB, per hand.

For each GRAB sequence x hand: retarget (cached), replay the whole cropped demo in physics with
`beta = 0` and `beta = 1`; prints the paper's SR, PE [cm], OE [deg] (one episode each) and the mean
object position error over all steps [cm] (defined even when the episode fails; up to the step where
the simulation diverged, if it did: the episode ends there as a failure); for the Retarget replay
also the steps before the object first leaves the test (PE > 3 cm or OE > 30 deg), and the expert's
fingertip error [mm] and frames with a finger joint faster than 10 rad/s.

usage: python benchmarks/replay_baseline.py [--seqs cubesmall_lift ...] [--hands shadow ...] [--fps 30]
    [--ik '{"init": "home", "hinge_lever": null, "smooth_weight": 10}']
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np
import torch

warnings.filterwarnings("ignore")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from retarget_speed import HANDS, grab_experts  # noqa: E402


def main() -> None:
    from unibyd.mdp.terminations import evaluation_failure
    from unibyd.retarget.ik import IKConfig
    from unibyd.sim.physics import PhysicsConfig
    from unibyd.sim.replay import replay
    from unibyd.sim.scene import build_scene
    from unibyd.sim.table import table_of

    ap = argparse.ArgumentParser()
    ap.add_argument("--seqs", nargs="+", default=["cubesmall_lift", "apple_lift", "cylindersmall_lift", "mug_lift"])
    ap.add_argument("--hands", nargs="+", default=list(HANDS))
    ap.add_argument("--fps", type=float, default=60.0, help="control rate [Hz] (the benchmark trains at 30)")
    ap.add_argument("--ik", type=json.loads, default={}, help="IKConfig fields as JSON")
    args = ap.parse_args()
    print(
        f"{'sequence':20s} {'hand':8s} {'steps':>5s} | Retarget: SR  PE   OE  mean PE"
        " | full support: SR  PE   OE  mean PE | held steps  tip mm  fast frames"
    )
    for seq, name, hand, prepared, shape, expert, report in grab_experts(
        args.seqs, args.hands, args.fps, ik=IKConfig(**args.ik)
    ):
        table = table_of(prepared, shape)
        physics = PhysicsConfig().at_rate(args.fps)
        scene = build_scene({"right": hand}, shape, table, expert.obj_pos[0], physics=physics)
        cells, held = [], 0
        for beta in (0.0, 1.0):
            r = replay(scene, expert, beta, shape=shape)
            m = r.metrics
            div = "" if r.diverged_at is None else f" (diverged at step {r.diverged_at})"
            cells.append(f"{m.sr:4.0%} {m.pe_cm:4.1f} {m.oe_deg:4.0f} {r.pe.mean() * 100:7.2f}{div}")
            if beta == 0.0:
                off = np.flatnonzero(evaluation_failure(torch.as_tensor(r.pe), torch.as_tensor(r.oe)).numpy())
                held = int(off[0]) if len(off) else len(r.pe)
        eh, m_ = expert.hands[0], hand.model
        fingers = np.setdiff1d(m_.jnt_qposadr, hand.wrist_qpos_adr)  # hinge / slide finger joints
        speed = np.abs(np.diff(eh.qpos[:, fingers], axis=0)) * args.fps
        fast = int((speed > 10.0).any(axis=1).sum())
        tip = report.hands[0].fingertip_err_mm
        print(
            f"{seq:20s} {name:8s} {expert.num_steps:5d} |          {cells[0]} |              {cells[1]} "
            f"| {held:5d}/{len(r.pe):<5d} {tip:6.1f} {fast:6d}",
            flush=True,
        )


if __name__ == "__main__":
    main()
