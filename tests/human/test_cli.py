"""`unibyd human inspect | synth | show`: outputs a person or a script can use, clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from unibyd.cli import main
from unibyd.human.synth import TASKS
from unibyd.viz.demo_video import CONTACT_COLOUR, HAND_COLOURS


def test_synth_list(capsys: pytest.CaptureFixture[str]) -> None:
    main(["human", "synth", "--list"])
    out = capsys.readouterr().out
    assert all(name in out for name in TASKS)


@pytest.fixture(scope="module")
def lift_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("synth") / "lift.npz"
    main(["human", "synth", "lift", "--out", str(path), "--seed", "5"])
    return path


def test_synth_then_inspect_json(lift_file: Path, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    capsys.readouterr()
    main(["human", "inspect", str(lift_file), "--json", "--plot", str(tmp_path / "c.png")])
    info = json.loads(capsys.readouterr().out)
    assert info["problems"] == [] and info["valid"] is True
    start, end = info["window"]
    assert 0 < start < end < info["frames"] and info["fps"] == 120.0
    assert info["hands"] == ["right"] and info["object"]["kind"] == "cylinder"
    assert set(info["contacts"]["right"]) == {"thumb", "index", "middle", "ring", "little"}
    assert info["contacts"]["right"]["thumb"] > 0.5 and info["meta"]["seed"] == 5
    assert Image.open(tmp_path / "c.png").size[0] > 500


def test_inspect_text_on_an_offhand_sequence(grab_dir: Path, shared: Path, capsys: pytest.CaptureFixture[str]) -> None:
    main(
        ["human", "inspect", str(grab_dir / "airplane_offhand_1.npz"), "--objects", str(shared / "assets" / "objects")]
    )
    out = capsys.readouterr().out
    assert "manipulation window: frames" in out and "impossible segment: frames" in out
    assert "warning: [object_unsupported]" in out


def test_inspect_reports_errors_in_json(tmp_path: Path, lift_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = dict(np.load(lift_file))
    data["obj_quat"] = data["obj_quat"] * 1.2  # not unit any more
    np.savez(tmp_path / "bad.npz", **data)
    main(["human", "inspect", str(lift_file)])  # a clean demo returns: exit status 0
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:  # a script can gate on it: 1 for a demo with errors
        main(["human", "inspect", str(tmp_path / "bad.npz"), "--json"])
    info = json.loads(capsys.readouterr().out)
    assert exc.value.code == 1 and info["valid"] is False and "quat_norm" in [p["code"] for p in info["problems"]]
    with pytest.raises(SystemExit) as exc:
        main(["human", "inspect", str(tmp_path / "bad.npz")])
    assert exc.value.code == 1 and "quat_norm" in capsys.readouterr().out


def test_show_png_draws_hand_and_contacts(lift_file: Path, tmp_path: Path) -> None:
    main(["human", "show", str(lift_file), "--out", str(tmp_path / "lift.png"), "--window"])
    img = np.asarray(Image.open(tmp_path / "lift.png").convert("RGB")).astype(int)
    assert img.shape == (720, 1440, 3)  # 2 x 3 moments of 480 x 360
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    assert HAND_COLOURS["right"][0] > HAND_COLOURS["right"][2] and CONTACT_COLOUR[1] > CONTACT_COLOUR[0]
    assert ((r > b + 100) & (r > g + 30)).sum() > 200, "no orange skeleton"
    assert ((g > r + 40) & (g > b + 40)).sum() > 20, "no green fingertip in contact"


def test_show_gif(lift_file: Path, tmp_path: Path) -> None:
    import imageio.v3 as iio

    out = tmp_path / "lift.gif"
    main(
        [
            "human",
            "show",
            str(lift_file),
            "--out",
            str(out),
            "--fps",
            "5",
            "--width",
            "160",
            "--height",
            "120",
            "--window",
        ]
    )
    frames = iio.imread(out, index=None)
    assert frames.shape[0] > 10 and frames.shape[1:3] == (120, 160)


def test_errors_exit_with_message(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["human", "inspect", str(tmp_path / "missing.npz")])
    assert exc.value.code == 2 and "does not exist" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["human", "show", str(tmp_path / "missing.npz"), "--out", str(tmp_path / "x.webm")])
    with pytest.raises(SystemExit) as exc:  # no converter exists yet, so none is offered
        main(["human", "convert", "oakink2", str(tmp_path)])
    assert exc.value.code == 2 and "convert" in capsys.readouterr().err


def test_show_mp4(lift_file: Path, tmp_path: Path) -> None:
    import imageio.v3 as iio

    out = tmp_path / "lift.mp4"
    main(["human", "show", str(lift_file), "--out", str(out), "--fps", "4", "--width", "160", "--height", "120"])
    frames = iio.imread(out, index=None)
    assert frames.shape[0] > 20 and frames.shape[1:3] == (120, 160)
    assert not list(tmp_path.glob(".*tmp*")), "the temporary video was left behind"


def test_inspect_a_folder(lift_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "lift.npz").write_bytes(lift_file.read_bytes())
    (tmp_path / "broken.npz").write_bytes(b"junk")
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        main(["human", "inspect", str(tmp_path), "--json"])
    assert exc.value.code == 1
    rows = {Path(r["file"]).name: r for r in json.loads(capsys.readouterr().out)}
    assert rows["lift.npz"]["valid"] and not rows["broken.npz"]["valid"]
    assert rows["broken.npz"]["problems"][0]["code"] == "unreadable"
    with pytest.raises(SystemExit) as exc:
        main(["human", "inspect", str(tmp_path)])
    assert exc.value.code == 1 and "2 demos, 1 valid, 1 with errors" in capsys.readouterr().out
