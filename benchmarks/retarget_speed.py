"""Retargeting speed and accuracy per hand, in the figures of `../shared/tools/peer_dexretarget.py`.

For each GRAB sequence and hand: the whole sequence at 30 Hz (every 4th frame, not cropped, as the
peer script does), solved by UniBYD's batched LM
  - `kp`: keypoints only (what dex-retargeting's `position` mode does),
  - `kp+contact`: with the object / table penetration terms (the default),
and the end-to-end `retarget_demo` on the cropped manipulation window (validation, mapping loop,
contact labels and MuJoCo penetration measurement included). Prints frames/s of the solve, mean and
p95 fingertip error [mm] (robot tip to the human tip it follows, world frame, unscaled), and the
deepest object / table penetration [mm] measured by MuJoCo.

Timings on a shared 2-core machine vary by up to 2x from run to run: `--repeat N` reports the best of N
solves (run the peer script as many times and take its best too, alternating with this one).

usage: python benchmarks/retarget_speed.py [--data DIR] [--hands DIR] [--seqs cubesmall_lift ...] [--only shadow ...]
           [--repeat N] [--no-pipeline]
       python benchmarks/retarget_speed.py --solvers   # LM against the paper's Adam, 60 frames
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

warnings.filterwarnings("ignore")
ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("UNIBYD_SHARED", ROOT.parent / "shared"))
HANDS = {
    "shadow": "shadow_hand/shadow_hand_right.urdf",
    "inspire": "inspire_hand/inspire_hand_right.urdf",
    "allegro": "allegro_hand/allegro_hand_right.urdf",
    "barrett": "barrett_hand/bhand_model.urdf",
    "panda": "panda_gripper/panda_gripper_glb.urdf",
}


def grab_experts(seqs, names, fps, **config):
    """For each GRAB sequence x shared hand: `(seq, name, hand, prepared demo, shape, expert, report)`,
    retargeted at `fps` with `RetargetConfig(**config)` (cached)."""
    from unibyd.hands.load import load_hand
    from unibyd.human.demo import load_demo
    from unibyd.human.prepare import prepare_demo
    from unibyd.retarget.pipeline import RetargetConfig, default_cache_dir, retarget_demo

    objects = [SHARED / "assets" / "objects"]
    for seq in seqs:
        demo = load_demo(SHARED / "data" / "grab_s1" / f"{seq}.npz")
        prepared = prepare_demo(demo, fps=fps, side="right", object_dirs=objects)
        shape = prepared.shape(objects)
        for name in names:
            hand = load_hand(str(SHARED / "assets" / "hands" / HANDS[name]))
            cfg = RetargetConfig(fps=fps, **config)
            expert, report = retarget_demo(demo, {"right": hand}, cfg, objects, cache_dir=default_cache_dir())
            yield seq, name, hand, prepared, shape, expert, report


def add_expert_args(ap: argparse.ArgumentParser) -> None:
    """The options that say which GRAB experts a benchmark builds (`experts_of`)."""
    ap.add_argument("--seqs", nargs="+", default=["cubesmall_lift"])
    ap.add_argument("--hands", nargs="+", default=list(HANDS))
    ap.add_argument("--fps", type=float, default=30.0, help="control rate [Hz] (the benchmark's)")
    ap.add_argument("--ik", type=json.loads, default={}, help="IKConfig fields as JSON")
    ap.add_argument("--choose-starts", nargs="*", default=[], help="RetargetConfig.choose_starts, e.g. home")


def experts_of(args: argparse.Namespace):
    """`grab_experts` of the options `add_expert_args` added."""
    from unibyd.retarget.ik import IKConfig

    config = {"ik": IKConfig(**args.ik), "choose_starts": tuple(args.choose_starts)}
    return grab_experts(args.seqs, args.hands, args.fps, **config)


def solve_and_measure(demo, hand, shape, cfg, mapping):
    """Solve every frame of one-hand `demo`: (ExpertHand, fingertip error per frame [mm], seconds)."""
    from unibyd.retarget.outputs import hand_outputs
    from unibyd.retarget.pipeline import retarget_track

    t0 = time.perf_counter()
    p, rot, q, mapping, _, _, raw = retarget_track(demo, demo.hands[0], hand, shape, cfg, mapping)
    dt = time.perf_counter() - t0
    eh = hand_outputs(hand, "right", p, rot, q, mapping, raw, np.zeros((demo.num_frames, 5), bool), None, demo)
    return eh, 1e3 * np.linalg.norm(eh.fingertips - eh.human_tips, axis=-1).mean(axis=1), dt


def parse_args() -> argparse.Namespace:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", type=Path, default=SHARED / "data" / "grab_s1")
    ap.add_argument("--hands", type=Path, default=SHARED / "assets" / "hands")
    ap.add_argument("--objects", type=Path, default=SHARED / "assets" / "objects")
    ap.add_argument("--seqs", nargs="+", default=["cubesmall_lift", "mug_drink_1"])
    ap.add_argument("--only", nargs="*", default=list(HANDS))
    ap.add_argument("--solvers", action="store_true", help="only compare LM with the paper's Adam on 60 frames")
    ap.add_argument("--repeat", type=int, default=1, help="solves per (sequence, hand, mode); the best is printed")
    ap.add_argument("--no-pipeline", action="store_true", help="skip the end-to-end pipeline rows")
    return ap.parse_args()


def main(args: argparse.Namespace) -> None:
    if not args.data.is_dir():
        sys.exit(f"no GRAB data at {args.data} (set UNIBYD_SHARED)")
    from unibyd.hands.load import load_hand
    from unibyd.human.demo import load_demo
    from unibyd.human.kinematics import resample
    from unibyd.retarget.expert import ExpertTrajectory
    from unibyd.retarget.loop import rule_candidates
    from unibyd.retarget.outputs import measure_penetration
    from unibyd.retarget.pipeline import RetargetConfig, retarget_demo, retarget_track
    from unibyd.sim.table import table_of

    print(
        f"{'sequence':18s} {'hand':8s} {'mode':11s} {'frames':>6s} {'fps':>6s} "
        f"{'tip mean':>8s} {'tip p95':>7s} {'obj pen':>7s} {'table':>6s}"
    )
    for seq in args.seqs:
        raw = load_demo(args.data / f"{seq}.npz")
        demo = resample(raw, 30.0)
        shape = demo.shape([args.objects])
        for name in args.only:
            hand = load_hand(str(args.hands / HANDS[name]))
            mapping = rule_candidates(hand)[0]
            for mode, contact in (("kp", False), ("kp+contact", True)):
                cfg = RetargetConfig(fps=30.0, crop=False, contact=contact)
                warm = demo.frames(slice(0, 8))
                retarget_track(warm, warm.hands[0], hand, shape, cfg, mapping)  # warm-up (and the object's grid)
                eh, err, dt = solve_and_measure(demo, hand, shape, cfg, mapping)
                for _ in range(args.repeat - 1):
                    dt = min(dt, solve_and_measure(demo, hand, shape, cfg, mapping)[2])
                ex = ExpertTrajectory(
                    30.0,
                    np.arange(demo.num_frames) / 30.0,
                    (eh,),
                    demo.obj_pos,
                    demo.obj_quat,
                    demo.obj_pos,
                    demo.obj_pos,
                )
                pen = measure_penetration(ex, {"right": hand}, shape, table_of(demo, shape))["right"]
                print(
                    f"{seq:18s} {name:8s} {mode:11s} {demo.num_frames:6d} {demo.num_frames / dt:6.0f} "
                    f"{err.mean():8.1f} "
                    f"{np.percentile(err, 95):7.1f} {1e3 * pen[0]:7.1f} {1e3 * pen[1]:6.1f}"
                )
            if args.no_pipeline:
                continue
            _, rep = retarget_demo(raw, {"right": hand}, RetargetConfig(fps=30.0), [args.objects])
            h = rep.hands[0]
            print(
                f"{seq:18s} {name:8s} {'pipeline':11s} {rep.frames:6d} {rep.frames / rep.seconds:6.0f} "
                f"{h.fingertip_err_mm:8.1f} "
                f"{h.fingertip_err_p95_mm:7.1f} {h.max_penetration_mm:7.1f} {h.max_table_penetration_mm:6.1f}"
                f"   (window, end to end, {len(h.rounds)} loop round(s), accepted={h.accepted})"
            )


def compare_solvers(args: argparse.Namespace) -> None:
    """LM (default) against the paper's Adam solver on 60 frames of each sequence's window, keypoints
    only and with contact: frames/s and fingertip error."""
    from unibyd.hands.load import load_hand
    from unibyd.human.demo import load_demo
    from unibyd.human.prepare import prepare_demo
    from unibyd.retarget.ik import IKConfig
    from unibyd.retarget.loop import rule_candidates
    from unibyd.retarget.pipeline import RetargetConfig

    print(
        f"\n{'sequence':18s} {'hand':8s} {'solver':6s} {'contact':7s} {'frames':>6s} {'fps':>7s} "
        f"{'tip mean':>8s} {'tip p95':>7s}"
    )
    for seq in args.seqs:
        demo = prepare_demo(load_demo(args.data / f"{seq}.npz"), fps=30.0, object_dirs=[args.objects])
        demo = demo.frames(slice(demo.num_frames // 2 - 30, demo.num_frames // 2 + 30))
        shape = demo.shape([args.objects])
        for name in args.only:
            hand = load_hand(str(args.hands / HANDS[name]))
            mapping = rule_candidates(hand)[0]
            for solver in ("lm", "adam"):
                for contact in (False, True):
                    cfg = RetargetConfig(fps=30.0, crop=False, contact=contact, ik=IKConfig(solver=solver))
                    _, err, dt = solve_and_measure(demo, hand, shape, cfg, mapping)
                    print(
                        f"{seq:18s} {name:8s} {solver:6s} {contact!s:7s} {demo.num_frames:6d} "
                        f"{demo.num_frames / dt:7.1f} {err.mean():8.1f} {np.percentile(err, 95):7.1f}"
                    )


if __name__ == "__main__":
    ARGS = parse_args()
    compare_solvers(ARGS) if ARGS.solvers else main(ARGS)
