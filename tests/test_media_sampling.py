"""Which frames a video shows: about the asked rate, the whole sequence, real time."""

from __future__ import annotations

import pytest

from unibyd.viz.demo_video import sampled_frames


def test_short_sequence_at_the_asked_rate() -> None:
    idx, rate = sampled_frames(90, 60.0, 20.0, 300)
    assert idx.tolist() == list(range(0, 90, 3)) and rate == 20.0


def test_long_episode_is_shown_whole_sparser_in_real_time() -> None:
    """GRAB window at 30 Hz, 667 steps: 300 frames at 20 Hz would stop at 20 s of 22 s; instead
    every 3rd step (223 frames) at 10 frames/s, the same 22 s."""
    idx, rate = sampled_frames(667, 30.0, 20.0, 300)
    assert len(idx) <= 300 and idx[0] == 0 and idx[-1] >= 667 - 3
    assert len(idx) / rate == pytest.approx(667 / 30.0, abs=3 / 30.0)
