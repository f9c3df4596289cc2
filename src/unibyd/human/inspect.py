"""A summary of one demonstration: what `unibyd human inspect` prints (and writes as JSON)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from unibyd.human.demo import HumanDemo
from unibyd.human.segment import ContactAnalysis
from unibyd.human.validate import validate_demo


def summarize(demo: HumanDemo, object_dirs: Sequence[Path | str] = ()) -> tuple[dict[str, Any], ContactAnalysis | None]:
    """A JSON-able summary (frames, fps, duration, object, window, contacts per finger, problems) and the
    contact analysis (None when the object's geometry is missing)."""
    problems, analysis = validate_demo(demo, object_dirs)
    info: dict[str, Any] = {
        "file": str(demo.path) if demo.path else None,
        "source": demo.source,
        "frames": demo.num_frames,
        "fps": demo.fps,
        "duration_s": round(demo.duration, 3),
        "hands": list(demo.sides),
        "object": {"name": demo.obj.name, "kind": demo.obj.kind, "size": list(demo.obj.size), "mass": demo.obj.mass},
        "window": None,
        "window_s": None,
        "contacts": {},
        "held_fraction": {},
        "impossible": [],
        "problems": [p.as_dict() for p in problems],
        "valid": not any(p.severity == "error" for p in problems),
    }
    if demo.meta:
        info["meta"] = {k: v for k, v in demo.meta.items() if k != "phases"}
    if analysis is not None:
        if analysis.window is not None:
            a, b = analysis.window
            info["window"] = [a, b]
            info["window_s"] = [round(a / demo.fps, 3), round(b / demo.fps, 3)]
        for side in demo.sides:
            info["contacts"][side] = analysis.contact_fraction(side)
            start, end = analysis.window or (0, demo.num_frames)
            held = analysis.held[side][start:end]
            info["held_fraction"][side] = round(float(np.mean(held)), 3) if len(held) else 0.0
        info["impossible"] = [[a, b] for a, b in analysis.impossible]
    return info, analysis


def format_summary(info: dict[str, Any]) -> str:
    """The summary as text for a terminal."""
    obj = info["object"]
    lines = [
        f"{info['file'] or info['source']}",
        f"  {info['frames']} frames at {info['fps']:g} Hz = {info['duration_s']:.2f} s; "
        f"hands: {', '.join(info['hands'])}",
        f"  object: {obj['name']} ({obj['kind']}{', size ' + str(obj['size']) if obj['size'] else ''})",
    ]
    if info["window"] is None:
        lines.append("  manipulation window: none")
    else:
        (a, b), (sa, sb) = info["window"], info["window_s"]
        lines.append(f"  manipulation window: frames {a}-{b} ({sa:.2f}-{sb:.2f} s)")
    for side, fractions in info["contacts"].items():
        shares = "  ".join(f"{f} {v:.0%}" for f, v in fractions.items())
        lines.append(f"  {side} fingertip contact in the window: {shares}; held {info['held_fraction'][side]:.0%}")
    for a, b in info["impossible"]:
        lines.append(f"  impossible segment: frames {a}-{b} (object floating, no hand near)")
    if not info["problems"]:
        lines.append("  problems: none")
    for p in info["problems"]:
        lines.append(f"  {p['severity']}: [{p['code']}] {p['message']}")
    return "\n".join(lines)
