"""`prepare_demo`: check, crop, resample and mirror in one call, on a real offhand sequence."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from unibyd.errors import DemoError
from unibyd.human.prepare import prepare_demo
from unibyd.human.segment import analyse_contacts
from unibyd.human.synth import synthesize


def test_prepare_offhand_for_a_left_hand_at_30hz(grab, object_dirs: list[Path]) -> None:
    demo = grab("cubesmall_offhand_1")
    ready = prepare_demo(demo, fps=30.0, side="left", object_dirs=object_dirs)
    assert ready.sides == ("left",) and ready.fps == 30.0
    assert ready.meta["prepared"] == ["crop", "resample 120->30 Hz", "mirror"]
    crop = ready.meta["crop"]
    assert abs(ready.duration - (crop["end"] - crop["start"] - 1) / demo.fps) < 1 / 30.0
    again = analyse_contacts(ready, ready.shape(object_dirs))
    assert not again.impossible and again.held["left"].mean() > 0.5


def test_prepare_rejects_bad_demos(grab, object_dirs: list[Path]) -> None:
    demo = grab("apple_lift")
    bad = demo.frames(slice(None))
    bad.obj_quat = bad.obj_quat * 1.5
    with pytest.raises(DemoError, match="obj_quat is not a unit quaternion"):
        prepare_demo(bad, object_dirs=object_dirs)
    with pytest.raises(DemoError, match="a two-hand demo"):
        prepare_demo(synthesize("lift_large"), side="right")
    np.testing.assert_array_equal(demo.obj_pos, grab("apple_lift").obj_pos)  # the input is not modified
