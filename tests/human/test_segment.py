"""Contact analysis and manipulation windows on real GRAB sequences.

The windows pinned here were checked by eye on the contact plots (`unibyd human inspect FILE --plot`):
every lift of the object lies inside, the approach and retreat outside.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from unibyd.errors import DemoError
from unibyd.human.segment import analyse_contacts, crop_to_window

# name: (start, end) of the window at 120 Hz, checked by eye
PINNED = {"apple_lift": (164, 2414), "mug_lift": (99, 4042), "knife_lift": (73, 3491)}
TOLERANCE = 12  # frames (0.1 s)


@pytest.mark.parametrize("name", list(PINNED))
def test_lift_window(grab, object_dirs: list[Path], name: str) -> None:
    demo = grab(name)
    ana = analyse_contacts(demo, demo.shape(object_dirs))
    assert ana.window is not None
    start, end = ana.window
    assert abs(start - PINNED[name][0]) <= TOLERANCE and abs(end - PINNED[name][1]) <= TOLERANCE
    lifted = np.flatnonzero(ana.height > 0.02)
    assert lifted.size and start < lifted[0] and lifted[-1] < end, "a lift lies outside the window"
    # while lifted the object is held: at least two fingertips within the contact distance
    assert ana.held["right"][lifted].mean() > 0.95
    assert not ana.impossible
    # the tips of a holding hand sit on the surface: within a few mm, not deep inside
    dist = ana.distance["right"][ana.held["right"]]
    assert np.median(np.sort(dist, axis=1)[:, 1]) < 0.006 and dist.min() > -0.02


@pytest.mark.parametrize("name", ["airplane_offhand_1", "mug_offhand_1", "cubesmall_offhand_1"])
def test_offhand_flagged_and_cut(grab, object_dirs: list[Path], name: str) -> None:
    demo = grab(name)
    ana = analyse_contacts(demo, demo.shape(object_dirs))
    assert ana.impossible, "the object floats with no recorded hand near it: must be flagged"
    cropped = crop_to_window(demo, object_dirs, analysis=ana)
    start, end = cropped.meta["crop"]["start"], cropped.meta["crop"]["end"]
    for a, b in ana.impossible:
        assert b <= start or a >= end, "an impossible segment survived the crop"
    again = analyse_contacts(cropped, cropped.shape(object_dirs))
    assert not again.impossible and again.held["right"].any()


def test_crop_rejects_with_reason(grab, object_dirs: list[Path]) -> None:
    demo = grab("apple_lift")
    still = demo.frames(slice(0, 100))  # the approach only: the object never moves
    with pytest.raises(DemoError, match="the hands never hold the object while it moves"):
        crop_to_window(still, object_dirs)
