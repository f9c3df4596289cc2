"""ARCTIC sequences retargeted to two hands and replayed: fingertip error and penetration per hand,
then the expert in physics with the shadow engine's full support (beta = 1) and without it (the
Retarget baseline), with the object's articulation error. Prints a markdown table; asserts nothing.

Run on a folder written by `unibyd human convert arctic` (retargeting is cached, so a second run
only replays): `python benchmarks/arctic_experts.py DIR [--sequences s1_box_use_01 ...] [--hand NAME]`.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from unibyd.hands.load import load_hand
from unibyd.human.demo import load_demo
from unibyd.human.prepare import prepare_demo
from unibyd.retarget.pipeline import RetargetConfig, default_cache_dir, retarget_demo
from unibyd.sim.physics import PhysicsConfig
from unibyd.sim.replay import replay
from unibyd.sim.scene import build_scene
from unibyd.sim.table import table_of

DEFAULT = ("s1_box_use_01", "s1_laptop_use_01", "s1_microwave_use_01", "s2_ketchup_use_01", "s1_box_grab_01")


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("folder", type=Path)
    parser.add_argument("--sequences", nargs="+", default=list(DEFAULT))
    parser.add_argument("--hand", default="five_finger_dexterous")
    args = parser.parse_args()
    hands = {"right": load_hand(args.hand), "left": load_hand(args.hand, mirror=True)}
    cfg = RetargetConfig(fps=30.0)
    print(
        "| sequence | frames | fingertip err R / L [mm] | penetration R / L [mm] | beta = 1: SR, PE [cm], "
        "articulation err mean / worst [deg] | beta = 0: SR, articulation err mean [deg] | retarget [s] |"
    )
    print("|---|---|---|---|---|---|---|")
    for name in args.sequences:
        demo = load_demo(args.folder / f"{name}.npz")
        start = time.perf_counter()
        expert, report = retarget_demo(demo, hands, cfg, cache_dir=default_cache_dir())
        seconds = time.perf_counter() - start
        prepared = prepare_demo(demo, fps=cfg.fps, crop=cfg.crop)
        shape = prepared.shape()
        scene = build_scene(hands, shape, table_of(prepared, shape), expert.obj_pos[0], PhysicsConfig().at_rate(30.0))
        full, none = (replay(scene, expert, beta, shape=shape) for beta in (1.0, 0.0))
        hr = {h.side: h for h in report.hands}
        tips = f"{hr['right'].fingertip_err_mm:.1f} / {hr['left'].fingertip_err_mm:.1f}"
        pen = f"{hr['right'].max_penetration_mm:.1f} / {hr['left'].max_penetration_mm:.1f}"
        ae1 = np.rad2deg(full.angle_error) if full.angle_error is not None else np.zeros(1)
        ae0 = np.rad2deg(none.angle_error) if none.angle_error is not None else np.zeros(1)
        m1, m0 = full.metrics, none.metrics
        print(
            f"| {name} | {expert.num_steps} | {tips} | {pen} | {m1.sr:.0%}, {m1.pe_cm:.2f}, {ae1.mean():.1f} / "
            f"{ae1.max():.1f} | {m0.sr:.0%}, {ae0.mean():.1f} | {seconds:.0f}{' (cached)' if report.cached else ''} |"
        )


if __name__ == "__main__":
    main()
