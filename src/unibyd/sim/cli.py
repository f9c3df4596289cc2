"""`unibyd replay`: an expert trajectory replayed in physics, scored with the paper's SR / PE / OE.

Without `--support` this is the paper's Retarget baseline (the hand tracks the expert; nothing else
holds the object); with `--support` the shadow engine's full object support acts (beta = 1).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from unibyd.retarget.cli import _Inputs
from unibyd.sim.backend import SimName
from unibyd.sim.grip import GripConfig
from unibyd.sim.physics import PhysicsConfig
from unibyd.sim.support import SupportConfig


@dataclasses.dataclass
class Replay(_Inputs):
    """Replay a retargeted demonstration in physics (retargets first, or reads the cache)."""

    support: bool = False
    """Apply the full object support (beta = 1); off: the Retarget baseline."""
    beta: float | None = None
    """Support share in [0, 1] (overrides `--support`)."""
    sim: SimName = "cpu"
    """Simulation backend."""
    physics: PhysicsConfig = dataclasses.field(default_factory=PhysicsConfig)
    grip: GripConfig = dataclasses.field(default_factory=GripConfig)
    gains: SupportConfig = dataclasses.field(default_factory=SupportConfig)
    json: bool = False
    """Print the result as JSON."""
    video: Path | None = None
    """Also write the expert (left) and the physics (right) side by side (.gif / .mp4)."""

    def run(self) -> None:
        import numpy as np

        from unibyd.sim.replay import replay
        from unibyd.sim.scene import build_scene
        from unibyd.sim.table import table_of

        demo, hands, cfg, expert, _, _ = self._run(progress=not self.json)
        prepared = self._prepared(demo, hands, cfg)
        shape = prepared.shape(self.objects)
        table = table_of(prepared, shape)
        physics = self.physics.at_rate(cfg.fps)
        scene = build_scene(hands, shape, table, expert.obj_pos[0], physics=physics)
        beta = self.beta if self.beta is not None else 1.0 if self.support else 0.0
        result = replay(scene, expert, beta, self.gains, self.sim, shape=shape, grip=self.grip, progress=not self.json)
        info = {
            "demo": str(self.demo), "hands": {s: h.name for s, h in hands.items()}, "beta": beta,
            **result.metrics.as_dict(), "success": result.success, "steps": len(result.pe),
            "max_pe_cm": float(result.pe.max(initial=0) * 100),
            "max_oe_deg": float(np.rad2deg(result.oe.max(initial=0))),
            "mean_tip_force_n": {s: float(f.sum(1).mean()) for s, f in result.tip_force.items()},
            "diverged_at_step": result.diverged_at, "object_mass_kg": float(scene.model.body_mass[scene.object_body]),
        }  # fmt: skip
        if result.angle_error is not None:  # an articulated object: how well its joint followed the demo's
            info["angle_error_deg"] = float(np.rad2deg(result.angle_error.mean())) if len(result.pe) else None
            info["max_angle_error_deg"] = float(np.rad2deg(result.angle_error.max(initial=0)))
        if self.video is not None:
            from unibyd.viz.replay_video import save_replay_media

            info["video"] = str(save_replay_media(scene, result.qpos, expert, hands, shape, table, self.video))
        if self.json:
            print(json.dumps(info, indent=1))
            return
        mode = "Retarget baseline (no support)" if beta == 0 else f"support beta = {beta:g}"
        print(f"{mode}: {info['steps']} steps at {cfg.fps:g} Hz, object {info['object_mass_kg'] * 1e3:.0f} g")
        print(
            f"  SR {info['SR']:.0%}  PE {info['PE_cm']:.2f} cm  OE {info['OE_deg']:.1f} deg  "
            f"(worst step: {info['max_pe_cm']:.2f} cm, {info['max_oe_deg']:.1f} deg)"
        )
        if "angle_error_deg" in info:
            print(
                f"  articulation error {info['angle_error_deg']:.1f} deg on average, "
                f"{info['max_angle_error_deg']:.1f} deg at worst"
            )
        if result.diverged_at is not None:
            print(f"  the simulation diverged at step {result.diverged_at}: the episode ends there, as a failure")
        if "video" in info:
            print(f"  video: {info['video']}")
