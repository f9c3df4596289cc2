"""`unibyd retarget`: a demonstration -> an expert trajectory for one or two robot hands;
`unibyd retarget show`: the same (read from the cache when computed before) as a side-by-side video."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Literal

from unibyd.retarget.ik_config import IKConfig
from unibyd.retarget.pipeline import RetargetConfig, default_cache_dir


@dataclasses.dataclass
class _Inputs:
    demo: Path
    """The demonstration file (`unibyd human synth` writes one; GRAB-layout files load as they are)."""
    hand: str = "five_finger_dexterous"
    """Robot hand for the right human hand (or for a one-hand demo of either side): a built-in name,
    a URDF/MJCF path or menagerie:NAME[/ENTRY]."""
    hand_left: str | None = None
    """Robot hand for the left human hand of a two-hand demo; default: `hand`, mirrored."""
    objects: tuple[Path, ...] = ()
    """Extra folders searched for object meshes (`<dir>/<name>/<name>.stl`)."""
    fps: float = 30.0
    """Control rate of the expert trajectory [Hz] (30: what the benchmark, `make demo` and every
    documented run use; the library's `RetargetConfig.fps` is 60)."""
    solver: Literal["lm", "adam"] = "lm"
    """`lm` (Levenberg-Marquardt, default) or the paper's `adam`."""
    contact: bool = True
    """Penalise penetration of the object and the table."""
    ik_init: Literal["home", "mid"] = IKConfig.init
    """Joint angles the IK starts from: the hand's construction pose (`home`) or mid-range
    (`IKConfig.init`)."""
    ik_smooth: float = IKConfig.smooth_weight
    """Weight of the IK's temporal smoothness (`IKConfig.smooth_weight`)."""
    ik_own_levers: bool = False
    """Each hinge's own lever in the smoothness (`IKConfig.hinge_lever = None`) instead of 3 cm."""
    ik_sweep: Literal["jacobi", "red_black"] = IKConfig.sweep
    """How LM meets the smoothness coupling (`IKConfig.sweep`; `red_black` wants `--ik-iters 50`)."""
    ik_iters: int = IKConfig.max_iters
    """LM iterations (`IKConfig.max_iters`)."""
    choose_starts: tuple[Literal["home", "mid"], ...] = ()
    """Further IK starts; each held segment keeps the one that holds the object in physics
    (`RetargetConfig.choose_starts`; one-hand demos)."""
    attract: float = IKConfig.attract_weight
    """Weight [1/m^2] of a pull onto the object's surface of the robot fingers whose human fingers
    touch it (`IKConfig.attract_weight`, e.g. 300; 0: off, the default; needs `--contact`)."""
    crop: bool = True
    """Cut the demo to its manipulation window first."""
    scale: float | None = None
    """Human -> robot size factor (estimated when omitted)."""
    virtual_finger: Literal["contact", "mean"] = "contact"
    """A finger following several human fingers (a gripper jaw: index + middle) follows them weighted
    toward the one nearest the object (`contact`) or their plain mean."""
    vf_opposition: float = RetargetConfig.vf_opposition
    """With `contact`: how much farther [m] a finger counts when it does not oppose the thumb
    (`RetargetConfig.vf_opposition`; 0: distance alone)."""
    surface_tips: bool = RetargetConfig.surface_tips
    """Move human fingertip targets inside the object onto its surface first."""
    refine_grasps: bool = RetargetConfig.refine_grasps
    """Re-pose the held segments by a search in physics until the expert's own actions keep the
    object on its path (`RetargetConfig.refine_grasps`; one-hand demos)."""
    search: bool = True
    """Search the mapping with the propose / validate / retarget / judge loop."""
    judge: Literal["rules", "llm"] = "rules"
    """Who proposes, validates and judges mappings: the rule-based roles, or a multimodal LLM behind an
    OpenAI-compatible chat API (`--llm-url`, `--llm-model`, key in $UNIBYD_LLM_API_KEY)."""
    llm_url: str | None = None
    """Base URL of the chat API (default $UNIBYD_LLM_URL), e.g. http://localhost:8000/v1."""
    llm_model: str | None = None
    """Model name (default $UNIBYD_LLM_MODEL, else gemini-2.5-pro)."""
    cache_dir: Path | None = None
    """Cache of expert trajectories (default: $XDG_CACHE_HOME/unibyd/experts)."""
    retarget_threads: int = 1
    """torch threads of the retargeting (`retarget.pipeline.SOLVE_THREADS`: 1 is fastest at its sizes,
    most of all on a busy machine); 0: torch's default (one per core)."""
    cache: bool = True
    """Read and write the cache of expert trajectories (`--no-cache`: recompute, and keep nothing)."""

    def _run(self, progress: bool):
        from unibyd.hands.load import load_hand
        from unibyd.human.demo import load_demo
        from unibyd.retarget.pipeline import retarget_demo

        demo = load_demo(self.demo)
        hands = {}
        if len(demo.sides) == 1:
            hands[demo.sides[0] if self.hand_left and demo.sides == ("left",) else "right"] = load_hand(
                self.hand_left if self.hand_left and demo.sides == ("left",) else self.hand
            )
        else:
            hands["right"] = load_hand(self.hand)
            hands["left"] = load_hand(self.hand_left) if self.hand_left else load_hand(self.hand, mirror=True)
        cfg = RetargetConfig(
            fps=self.fps, crop=self.crop, scale=self.scale, contact=self.contact, search=self.search,
            virtual_finger=self.virtual_finger, vf_opposition=self.vf_opposition, surface_tips=self.surface_tips,
            refine_grasps=self.refine_grasps, choose_starts=self.choose_starts,
            ik=IKConfig(solver=self.solver, init=self.ik_init, attract_weight=self.attract,
                        smooth_weight=self.ik_smooth, hinge_lever=None if self.ik_own_levers else IKConfig.hinge_lever,
                        sweep=self.ik_sweep, max_iters=self.ik_iters),
        )  # fmt: skip
        roles = None
        if self.judge == "llm":
            from unibyd.retarget.llm import ChatClient, llm_roles

            roles = llm_roles(ChatClient.from_env(self.llm_url, self.llm_model))
        cache = (self.cache_dir or default_cache_dir()) if self.cache else None
        expert, report = retarget_demo(demo, hands, cfg, self.objects, cache_dir=cache, progress=progress, roles=roles,
                                       threads=self.retarget_threads or None)  # fmt: skip
        return demo, hands, cfg, expert, report, cache

    def _prepared(self, demo, hands: dict, cfg: RetargetConfig):
        """The demo prepared as the retargeting saw it (same rate, crop and side): step t = expert step t."""
        from unibyd.human.prepare import prepare_demo

        side = next(iter(hands)) if len(demo.hands) == 1 else None
        return prepare_demo(demo, fps=cfg.fps, side=side, object_dirs=self.objects, crop=cfg.crop)


@dataclasses.dataclass
class Retarget(_Inputs):
    """Retarget a demonstration (.npz) to a robot hand; writes an ExpertTrajectory (.npz). Also:
    `unibyd retarget show --demo FILE --hand HAND --out FILE.gif` renders the expert beside the human."""

    out: Path | None = None
    """Where to write the expert trajectory; default: the cache folder."""
    json: bool = False
    """Print the measurements as JSON."""

    def run(self) -> None:
        _, _, _, expert, report, cache = self._run(progress=not self.json)
        path = expert.save(self.out) if self.out is not None else cache / f"{expert.meta['key']}.npz" if cache else None
        summary = report.summary() | {"out": str(path) if path else None}
        if self.json:
            print(json.dumps(summary, indent=1))
            return
        for h in report.hands:
            print(
                f"{h.side} -> {h.hand}: fingertip error {h.fingertip_err_mm:.1f} mm "
                f"(p95 {h.fingertip_err_p95_mm:.1f}), "
                f"keypoints {h.keypoint_err_mm:.1f} mm, penetration object {h.max_penetration_mm:.1f} / table "
                f"{h.max_table_penetration_mm:.1f} mm, scale {h.scale:.2f}, mapping "
                f"{_mapping_status(h.accepted, len(h.rounds))}"
            )
        for c in expert.meta.get("chosen", []):  # `--choose-starts`: each held segment's replays
            errors = ", ".join(f"{i} {e:.0f} mm" for i, e in zip(c["starts"], c["error_mm"], strict=True))
            print(f"held frames {c['start']}-{c['end'] - 1}: worst object error {errors} -> {c['init']}")
        print(f"{report.frames} frames in {report.seconds:.2f} s{' (cached)' if report.cached else ''} -> {path}")


@dataclasses.dataclass
class RetargetShow(_Inputs):
    """Render the human demonstration and the retargeted robot side by side (.mp4, .gif or .png)."""

    out: Path = Path("out/retarget.gif")
    """The video (.mp4 / .gif) or picture strip (.png) to write."""
    video_fps: float = 20.0
    """Frame rate of the video."""

    def run(self) -> None:
        from unibyd.viz.expert_video import save_expert_media

        demo, hands, cfg, expert, report, _ = self._run(progress=True)
        prepared = self._prepared(demo, hands, cfg)
        path = save_expert_media(expert, prepared, hands, prepared.shape(self.objects), self.out, fps=self.video_fps)
        print(f"{report.frames} steps -> {path}")


def _mapping_status(accepted: bool | None, rounds: int) -> str:
    if accepted is None:
        return "as given"
    return "accepted" if accepted else f"best of {rounds} (none accepted)"
