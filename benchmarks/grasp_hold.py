"""Do retargeted GRAB grasps hold without support? The measurement behind `PhysicsConfig`'s defaults.

For each GRAB sequence x hand: retarget (cached), take up to 8 lifted grasp frames (`sim.hold.grasp_frames`),
settle each grasp for 0.5 s on the object support, release, and hold 5 s; prints how many frames held
with under 5 mm of slip (object in the wrist frame) and the median slip. `--variants` also runs the
physics / grip variants the defaults were chosen against.

usage: python benchmarks/grasp_hold.py [--seqs cubesmall_lift ...] [--hands shadow ...] [--variants] [--attract W]
    [--ik '{"init": "mid"}']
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
sys.path.insert(0, str(ROOT / "benchmarks"))
from retarget_speed import HANDS, SHARED  # noqa: E402

VARIANTS: dict[str, tuple[dict, tuple[float, float]]] = {
    # name: (PhysicsConfig overrides, (grip depth [m], grip force [N]))
    "default": ({}, (0.0, 5.0)),
    "substeps 8": ({"substeps": 8}, (0.0, 5.0)),
    "impratio 1": ({"impratio": 1.0}, (0.0, 5.0)),
    "condim 3": ({"object_condim": 3}, (0.0, 5.0)),
    "no grip preload": ({}, (0.0, 0.0)),
    "grip 5 mm": ({}, (0.005, 0.0)),
    "grip 10 mm": ({}, (0.01, 0.0)),
    "grip 20 mm": ({}, (0.02, 0.0)),
}


def main() -> None:
    from unibyd.hands.load import load_hand
    from unibyd.human.demo import load_demo
    from unibyd.human.prepare import prepare_demo
    from unibyd.retarget.ik import IKConfig
    from unibyd.retarget.pipeline import RetargetConfig, default_cache_dir, retarget_demo
    from unibyd.sim.grip import GripConfig
    from unibyd.sim.hold import hold
    from unibyd.sim.physics import PhysicsConfig

    ap = argparse.ArgumentParser()
    ap.add_argument("--data", type=Path, default=SHARED / "data" / "grab_s1")
    ap.add_argument("--seqs", nargs="+", default=["cubesmall_lift", "apple_lift", "cylindersmall_lift", "mug_lift"])
    ap.add_argument("--hands", nargs="+", default=list(HANDS))
    ap.add_argument("--attract", type=float, default=None, help="IKConfig.attract_weight (default: the default)")
    ap.add_argument("--ik", type=json.loads, default={}, help='other IKConfig fields as JSON, e.g. \'{"init": "mid"}\'')
    ap.add_argument("--variants", action="store_true")
    ap.add_argument("--only", nargs="+", choices=list(VARIANTS), help="with --variants: just these")
    args = ap.parse_args()
    objects = [SHARED / "assets" / "objects"]
    names = (args.only or list(VARIANTS)) if args.variants else ["default"]
    print(f"{'sequence':20s} {'hand':8s} {'variant':16s} {'held':>6s} {'median slip mm':>15s}  per-frame max slip [mm]")
    for seq in args.seqs:
        demo = load_demo(args.data / f"{seq}.npz")
        prepared = prepare_demo(demo, fps=60.0, side="right", object_dirs=objects, crop=True)
        shape = prepared.shape(objects)
        for name in args.hands:
            hand = load_hand(str(SHARED / "assets" / "hands" / HANDS[name]))
            ik = IKConfig(**args.ik, **({} if args.attract is None else {"attract_weight": args.attract}))
            expert, _ = retarget_demo(
                demo, {"right": hand}, RetargetConfig(ik=ik), objects, cache_dir=default_cache_dir()
            )
            for v in names:
                phys, (depth, force) = VARIANTS[v]
                t = time.perf_counter()
                try:
                    grip = GripConfig(depth=depth, force=force)
                    r = hold({"right": hand}, shape, expert, PhysicsConfig(**phys), grip=grip)
                except ValueError as e:
                    print(f"{seq:20s} {name:8s} {v:16s} skipped: {e}")
                    continue
                slips = np.minimum(r.max_slip_m * 1e3, 999.0)
                print(
                    f"{seq:20s} {name:8s} {v:16s} {int(r.held().sum()):>3d}/{len(r.frames):<2d} "
                    f"{np.median(slips):15.1f}  {' '.join(f'{s:.1f}' for s in slips)}  "
                    f"({time.perf_counter() - t:.0f} s)",
                    flush=True,
                )


if __name__ == "__main__":
    os.environ.setdefault("MUJOCO_GL", "egl")
    main()
