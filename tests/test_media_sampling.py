"""Which frames a video shows: about the asked rate, the whole sequence, real time."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from unibyd.viz.demo_video import pad_to_block, sampled_frames, write_media


def test_short_sequence_at_the_asked_rate() -> None:
    idx, rate = sampled_frames(90, 60.0, 20.0, 300)
    assert idx.tolist() == list(range(0, 90, 3)) and rate == 20.0


def test_long_episode_is_shown_whole_sparser_in_real_time() -> None:
    """GRAB window at 30 Hz, 667 steps: 300 frames at 20 Hz would stop at 20 s of 22 s; instead
    every 3rd step (223 frames) at 10 frames/s, the same 22 s."""
    idx, rate = sampled_frames(667, 30.0, 20.0, 300)
    assert len(idx) <= 300 and idx[0] == 0 and idx[-1] >= 667 - 3
    assert len(idx) / rate == pytest.approx(667 / 30.0, abs=3 / 30.0)


def test_mp4_frames_are_padded_not_rescaled(tmp_path: Path) -> None:
    """The replay video's 800 x 300 frames: padded to 800 x 304 by repeating the bottom row, so the
    picture keeps its rows (up to the codec); ffmpeg's own fix would stretch it by 304 / 300."""
    import imageio.v3 as iio

    image = np.full((300, 800, 3), 20, np.uint8)
    image[144:160] = 230  # a bright band on macroblock rows; the bottom row red
    image[-1] = (255, 0, 0)
    padded = pad_to_block(image)
    assert padded.shape == (304, 800, 3) and (padded[:300] == image).all() and (padded[300:] == image[-1]).all()
    assert pad_to_block(padded).shape == (304, 800, 3)
    frames = iio.imread(write_media([image] * 4, tmp_path / "clip.mp4", 10.0), index=None)
    assert frames.shape == (4, 304, 800, 3)
    rows = frames[0, :, 100:700].mean(axis=(1, 2))
    # the band stays on rows 144-159; stretched, it would cover rows 146-161
    assert rows[144] > 200 and rows[159] > 200 and rows[161] < 50 and rows[142] < 50
