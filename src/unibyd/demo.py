"""`make demo` / `unibyd demo`: the pipeline on built-in defaults.

At this stage of the project the pipeline is the hand layer and the demonstrations: every
built-in hand, left and right, is built, its morphology derived, held still under gravity for 1 s
as a physics check, and rendered with its fingertips marked; then a one-hand and a two-hand
synthetic demonstration are made, validated, analysed and rendered (a GIF, a picture strip and the
contact plot). Later stages (retargeting, training) extend this job.
"""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
from tqdm import tqdm

from unibyd.fileio import atomic_write
from unibyd.hands import builtin
from unibyd.hands.load import load_hand
from unibyd.viz.render import render_views, save_contact_sheet, save_hand_picture

DEMO_TASKS = ("pour", "handover_r2l")
"""The synthetic demonstrations made by the demo: one hand and two hands."""


def run_demo(out: Path) -> dict[str, dict[str, object]]:
    """Build, check and render every built-in hand into `out`, then make, check and render the
    synthetic demonstrations `DEMO_TASKS` into `out/human`; returns the hands' summary it writes."""
    summary = _hands(out)
    _demonstrations(out / "human")
    return summary


def _demonstrations(out: Path) -> None:
    from unibyd.human.inspect import format_summary, summarize
    from unibyd.human.synth import synthesize
    from unibyd.viz.demo_video import save_demo_media
    from unibyd.viz.plots import plot_contacts

    for task in tqdm(DEMO_TASKS, desc="synthetic demonstrations", unit="demo"):
        demo = synthesize(task, seed=0)
        demo.save(out / f"{task}.npz")
        info, analysis = summarize(demo)
        assert analysis is not None  # primitives need no files
        shape = demo.shape()
        plot_contacts(demo, analysis, out / f"{task}_contacts.png", title=f"synthetic {task} (seed 0)")
        save_demo_media(demo, shape, out / f"{task}.png", contacts=analysis.contact)
        save_demo_media(demo, shape, out / f"{task}.gif", fps=12, size=(320, 240), contacts=analysis.contact)
        tqdm.write(format_summary(info))
    print(
        f"\ndemonstrations: {out}/ (.npz, .gif, .png strip, _contacts.png); try `unibyd human inspect {out}/pour.npz`"
    )


def _hands(out: Path) -> dict[str, dict[str, object]]:
    out.mkdir(parents=True, exist_ok=True)
    names = [n for n in builtin.names() if n not in builtin.BUILDERS]
    summary: dict[str, dict[str, object]] = {}
    fronts = []
    for name in tqdm(names, desc="built-in hands", unit="hand"):
        hand = load_hand(name)
        data = hand.make_data()
        start = data.xpos[1].copy()
        for _ in range(round(1.0 / hand.model.opt.timestep)):
            mujoco.mj_step(hand.model, data)
        info = hand.describe()
        info["hold_drift_mm"] = round(float(np.linalg.norm(data.xpos[1] - start)) * 1e3, 4)
        views = render_views(hand)  # rendered once: the hand's own picture and the contact sheet
        info["png"] = str(save_hand_picture(hand, out / f"{name}.png", views=views))
        summary[name] = info
        fronts.append((hand, views["front"]))
    sheet = save_contact_sheet(fronts, out / "hands.png")
    atomic_write(out / "hands.json", json.dumps(summary, indent=2).encode())
    print(f"\n{'hand':36s} descriptor      mass[kg]  1s-hold drift[mm]")
    for name, info in summary.items():
        print(f"{name:36s} {info['descriptor']!s:15s} {info['mass_kg']:8.3f}  {info['hold_drift_mm']:.4f}")
    print(f"\nall hands: {sheet}; one picture per hand and hands.json in {out}/")
    return summary
