"""A run folder is relocatable: trained with relative paths, moved elsewhere, its demonstration
deleted, it still loads (from its own copy) wherever the command runs."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from tests.rl.conftest import TINY_ARGS


def test_a_moved_run_loads_from_its_copy_of_the_demo(lift_file: Path, tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:  # fmt: skip
    from unibyd.cli import main
    from unibyd.rl.load import RunError, load_run

    work = tmp_path / "work"
    (work / "demos").mkdir(parents=True)
    shutil.copy(lift_file, work / "demos" / "lift.npz")
    monkeypatch.chdir(work)  # every path below is relative, as a user types them
    main(["train", "--demo", "demos/lift.npz", "--hand", "parallel_gripper", "--fps", "30", "--run", "runs/a",
          "--quiet", *TINY_ARGS, "--train.max-epochs", "1", "--train.eval-every", "0"])  # fmt: skip
    recorded = json.loads((work / "runs/a/config.json").read_text())["inputs"]
    assert recorded["demo"] == str(work / "demos/lift.npz") and recorded["run_dir"] == str(work / "runs/a")
    assert (work / "runs/a/inputs/lift.npz").read_bytes() == lift_file.read_bytes()

    moved = tmp_path / "elsewhere" / "a"
    shutil.move(str(work / "runs/a"), moved)
    shutil.rmtree(work)  # the demo and the folder training ran in are gone
    monkeypatch.chdir(tmp_path)
    run = load_run(moved, "last")
    assert run.inputs.demo == moved / "inputs/lift.npz" and run.inputs.run_dir == moved
    assert run.epoch == 1 and run.tasks[0].name == "lift/parallel_gripper_right"

    (moved / "inputs/lift.npz").unlink()
    with pytest.raises(RunError, match=r"demonstration .*lift\.npz does not exist, and the run holds no copy"):
        load_run(moved, "last")
