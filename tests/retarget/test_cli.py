"""`unibyd retarget` and `unibyd retarget show`."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from unibyd.cli import main
from unibyd.human.synth.tasks import synthesize
from unibyd.retarget.expert import load_expert


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory) -> Path:
    return synthesize("lift", seed=1).save(tmp_path_factory.mktemp("demo") / "lift.npz")


def test_retarget_json_writes_an_expert(demo_file: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "expert.npz"
    main(["retarget", "--demo", str(demo_file), "--hand", "parallel_gripper", "--fps", "20", "--out", str(out),
          "--cache-dir", str(tmp_path / "cache"), "--json"])  # fmt: skip
    info = json.loads(capsys.readouterr().out)
    for key in ("fingertip_err_mm", "keypoint_err_mm", "max_penetration_mm", "seconds", "frames"):
        assert key in info
    expert = load_expert(out)
    assert expert.num_steps == info["frames"] and expert.fps == 20.0
    # the second run is read from the cache
    main(
        [
            "retarget",
            "--demo",
            str(demo_file),
            "--hand",
            "parallel_gripper",
            "--fps",
            "20",
            "--cache-dir",
            str(tmp_path / "cache"),
            "--json",
        ]
    )
    assert json.loads(capsys.readouterr().out)["cached"] is True
    # another IK start is another result, not the cached one, and the expert records it
    home = tmp_path / "home.npz"
    main(["retarget", "--demo", str(demo_file), "--hand", "parallel_gripper", "--fps", "20", "--out", str(home),
          "--cache-dir", str(tmp_path / "cache"), "--ik-init", "home", "--json"])  # fmt: skip
    assert json.loads(capsys.readouterr().out)["cached"] is False
    assert load_expert(home).meta["config"]["ik"]["init"] == "home"
    assert load_expert(out).meta["config"]["ik"]["init"] == "mid"


def test_retarget_show_writes_a_gif(demo_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "side_by_side.gif"
    main(
        [
            "retarget",
            "show",
            "--demo",
            str(demo_file),
            "--hand",
            "parallel_gripper",
            "--fps",
            "10",
            "--no-cache",
            "--out",
            str(out),
        ]
    )
    from PIL import Image

    with Image.open(out) as im:
        assert im.n_frames > 5 and im.size[0] == 2 * im.size[1] * 4 // 3  # two 4:3 panels side by side


def test_bad_inputs_exit_with_a_message(demo_file: Path, tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit) as e:
        main(["retarget", "--demo", str(tmp_path / "missing.npz"), "--hand", "parallel_gripper"])
    assert e.value.code == 2 and "missing.npz" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["retarget", "--demo", str(demo_file), "--hand", "no_such_hand", "--no-cache"])
    assert "no_such_hand" in capsys.readouterr().err


def test_the_waits_say_what_they_are_doing(demo_file: Path, tmp_path: Path, capsys, monkeypatch) -> None:
    """Without `--json` the mapping rounds, the distance grid's build and the frames each have a bar."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))  # no distance grid on disk yet
    monkeypatch.setattr("unibyd.retarget.pipeline._SDF_CACHE", {})  # nor in memory
    main(["retarget", "--demo", str(demo_file), "--hand", "three_finger", "--fps", "20", "--no-cache"])
    err = capsys.readouterr().err
    assert "mapping three_finger_right" in err and "round" in err
    assert "distance grid of" in err and "retarget" in err and "frame" in err
