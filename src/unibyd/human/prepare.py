"""From a demonstration file to what retargeting consumes: validated, cropped, resampled, on the right side."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from unibyd.errors import DemoError
from unibyd.human.demo import HumanDemo, Side
from unibyd.human.kinematics import resample
from unibyd.human.mirror import mirror_demo
from unibyd.human.segment import crop_to_window
from unibyd.human.validate import check_demo


def prepare_demo(
    demo: HumanDemo,
    fps: float | None = None,
    side: Side | None = None,
    object_dirs: Sequence[Path | str] = (),
    crop: bool = True,
) -> HumanDemo:
    """`demo` checked (`DemoError` listing every error), cut to its manipulation window without
    impossible segments, resampled to `fps` [Hz] and mirrored when its single hand is not `side`.

    A two-hand demo cannot be given a `side`; `meta["prepared"]` records what was done.
    """
    analysis = check_demo(demo, object_dirs)
    steps: list[str] = []
    out = demo
    if crop:
        out = crop_to_window(demo, object_dirs, analysis=analysis)
        steps.append("crop")
    if fps is not None and fps != out.fps:
        out = resample(out, fps)
        steps.append(f"resample {demo.fps:g}->{fps:g} Hz")
    if side is not None and out.sides != (side,):
        if len(out.hands) != 1:
            raise DemoError(f"a two-hand demo ({', '.join(out.sides)}) cannot be turned into a {side} hand demo")
        out = mirror_demo(out)
        steps.append("mirror")
    return out.frames(slice(None), prepared=steps)
