"""The Retarget baseline (physics replay, no support) and the full-support replay on GRAB, per hand.

For each GRAB sequence x hand: retarget (cached), replay the whole cropped demo in physics with
`beta = 0` and `beta = 1`; prints the paper's SR, PE [cm], OE [deg] (one episode each) and the mean
object position error over all steps [cm] (defined even when the episode fails; up to the step where
the simulation diverged, if it did: the episode ends there as a failure).

usage: python benchmarks/replay_baseline.py [--seqs cubesmall_lift ...] [--hands shadow ...]
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

warnings.filterwarnings("ignore")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from retarget_speed import HANDS, SHARED  # noqa: E402


def main() -> None:
    from unibyd.hands.load import load_hand
    from unibyd.human.demo import load_demo
    from unibyd.human.prepare import prepare_demo
    from unibyd.retarget.pipeline import RetargetConfig, default_cache_dir, retarget_demo
    from unibyd.sim.physics import PhysicsConfig
    from unibyd.sim.replay import replay
    from unibyd.sim.scene import build_scene
    from unibyd.sim.table import table_of

    ap = argparse.ArgumentParser()
    ap.add_argument("--seqs", nargs="+", default=["cubesmall_lift", "apple_lift", "cylindersmall_lift", "mug_lift"])
    ap.add_argument("--hands", nargs="+", default=list(HANDS))
    args = ap.parse_args()
    objects = [SHARED / "assets" / "objects"]
    print(
        f"{'sequence':20s} {'hand':8s} {'steps':>5s} | Retarget: SR  PE   OE  mean PE"
        " | full support: SR  PE   OE  mean PE"
    )
    for seq in args.seqs:
        demo = load_demo(SHARED / "data" / "grab_s1" / f"{seq}.npz")
        prepared = prepare_demo(demo, fps=60.0, side="right", object_dirs=objects)
        shape = prepared.shape(objects)
        for name in args.hands:
            hand = load_hand(str(SHARED / "assets" / "hands" / HANDS[name]))
            expert, _ = retarget_demo(demo, {"right": hand}, RetargetConfig(), objects, cache_dir=default_cache_dir())
            table = table_of(prepared, shape)
            scene = build_scene({"right": hand}, shape, table, expert.obj_pos[0], physics=PhysicsConfig())
            cells = []
            for beta in (0.0, 1.0):
                r = replay(scene, expert, beta, shape=shape)
                m = r.metrics
                div = "" if r.diverged_at is None else f" (diverged at step {r.diverged_at})"
                cells.append(f"{m.sr:4.0%} {m.pe_cm:4.1f} {m.oe_deg:4.0f} {r.pe.mean() * 100:7.2f}{div}")
            print(
                f"{seq:20s} {name:8s} {expert.num_steps:5d} |          {cells[0]} |              {cells[1]}", flush=True
            )


if __name__ == "__main__":
    main()
