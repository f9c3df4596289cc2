"""The `unibyd` command: listing, showing (text, JSON, PNG) and error exits."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from unibyd.cli import main
from unibyd.hands.build import ROLE_COLOURS


def test_hands_lists_builtins(capsys: pytest.CaptureFixture[str]) -> None:
    main(["hands"])
    out = capsys.readouterr().out
    assert "three_finger_left" in out and "[3, 10, 11]" in out


def test_show_json(capsys: pytest.CaptureFixture[str]) -> None:
    main(["hands", "show", "five_finger_underactuated_left", "--json"])
    info = json.loads(capsys.readouterr().out)
    assert info["n_fingers"] == 5 and info["dof"] == 6 and info["n_bodies"] == 12
    assert info["descriptor"] == [5, 6, 12]
    assert [t["role"] for t in info["fingertips"]] == ["thumb", "index", "middle", "ring", "little"]
    assert all(len(t["position"]) == 3 for t in info["fingertips"])


def test_show_png_marks_fingertips(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "gripper.png"
    main(["hands", "show", "parallel_gripper", "--png", str(png)])
    img = np.asarray(Image.open(png).convert("RGB")).astype(int)
    assert img.shape == (720, 720, 3)
    for role in ("thumb", "index"):  # a marker of each role's colour is visible
        colour = np.array(ROLE_COLOURS[role][:3]) * 255
        close = np.abs(img - colour).sum(axis=2) < 60
        assert close.sum() > 30, role
    assert "picture" in capsys.readouterr().out


def test_show_unknown_hand_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["hands", "show", "inspir"])
    assert exit_.value.code == 2
    assert "unknown hand 'inspir'" in capsys.readouterr().err
