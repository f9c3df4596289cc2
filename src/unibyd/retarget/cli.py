"""`unibyd retarget`: a demonstration -> an expert trajectory for one or two robot hands."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Literal

from unibyd.retarget.ik import IKConfig
from unibyd.retarget.pipeline import RetargetConfig, default_cache_dir


@dataclasses.dataclass
class Retarget:
    """Retarget a demonstration (.npz) to a robot hand; writes an ExpertTrajectory (.npz)."""

    demo: Path
    """The demonstration file (`unibyd human synth` writes one; GRAB-layout files load as they are)."""
    hand: str = "five_finger_dexterous"
    """Robot hand for the right human hand (or for a one-hand demo of either side): a built-in name,
    a URDF/MJCF path or menagerie:NAME[/ENTRY]."""
    hand_left: str | None = None
    """Robot hand for the left human hand of a two-hand demo; default: `hand`, mirrored."""
    out: Path | None = None
    """Where to write the expert trajectory; default: the cache folder."""
    objects: tuple[Path, ...] = ()
    """Extra folders searched for object meshes (`<dir>/<name>/<name>.stl`)."""
    fps: float = 60.0
    """Control rate of the expert trajectory [Hz]."""
    solver: Literal["lm", "adam"] = "lm"
    """`lm` (Levenberg-Marquardt, default) or the paper's `adam`."""
    contact: bool = True
    """Penalise penetration of the object and the table."""
    crop: bool = True
    """Cut the demo to its manipulation window first."""
    scale: float | None = None
    """Human -> robot size factor (estimated when omitted)."""
    cache_dir: Path | None = None
    """Cache of expert trajectories (default: $XDG_CACHE_HOME/unibyd/experts)."""
    no_cache: bool = False
    """Recompute even when a cached result exists."""
    json: bool = False
    """Print the measurements as JSON."""

    def run(self) -> None:
        from unibyd.hands.load import load_hand
        from unibyd.human.demo import load_demo
        from unibyd.retarget.pipeline import retarget_demo

        demo = load_demo(self.demo)
        hands = {}
        if "right" in demo.sides or len(demo.sides) == 1:
            hands["right"] = load_hand(self.hand)
        if "left" in demo.sides and len(demo.sides) == 2:
            hands["left"] = load_hand(self.hand_left) if self.hand_left else load_hand(self.hand, mirror=True)
        cfg = RetargetConfig(fps=self.fps, crop=self.crop, scale=self.scale, contact=self.contact, ik=IKConfig(solver=self.solver))
        cache = None if self.no_cache else (self.cache_dir or default_cache_dir())
        expert, report = retarget_demo(demo, hands, cfg, self.objects, cache_dir=cache, progress=not self.json)
        path = expert.save(self.out) if self.out is not None else cache / f"{expert.meta['key']}.npz" if cache else None
        summary = report.summary() | {"out": str(path) if path else None}
        if self.json:
            print(json.dumps(summary, indent=1))
            return
        for h in report.hands:
            print(
                f"{h.side} -> {h.hand}: fingertip error {h.fingertip_err_mm:.1f} mm (p95 {h.fingertip_err_p95_mm:.1f}), "
                f"keypoints {h.keypoint_err_mm:.1f} mm, penetration object {h.max_penetration_mm:.1f} / table "
                f"{h.max_table_penetration_mm:.1f} mm, scale {h.scale:.2f}"
            )
        print(f"{report.frames} frames in {report.seconds:.2f} s{' (cached)' if report.cached else ''} -> {path}")
