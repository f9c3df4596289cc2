"""A two-stage method (ManipTrans-style) trained by `unibyd train --method` as `unibyd bench` runs it."""

from __future__ import annotations

import json
from pathlib import Path

from tests.rl.conftest import TINY_ARGS


def test_train_runs_a_two_stage_method(lift_file: Path, tmp_path: Path) -> None:
    """`unibyd train --method maniptrans`: the hand-only imitator on a third of the epochs first, then
    the residual policy on it for the rest (what `unibyd bench` runs)."""
    from unibyd.cli import main

    run = tmp_path / "mt"
    main(["train", "--demo", str(lift_file), "--hand", "parallel_gripper", "--fps", "30", "--run", str(run),
          "--quiet", "--method", "maniptrans", *TINY_ARGS, "--max-epochs", "3", "--train.eval-every", "0"])  # fmt: skip
    first = json.loads((run / "imitator/config.json").read_text())
    second = json.loads((run / "config.json").read_text())
    assert (run / "imitator/done").exists() and first["inputs"]["hand_only"] and first["inputs"]["method"] == "base"
    assert first["resolved"]["max_epochs"] == 1 and second["resolved"]["max_epochs"] == 2
    assert second["inputs"]["method"] == "maniptrans" and second["resolved"]["ppo"]["kl_target"] == 0.008
    assert second["resolved"]["base_policy"] == str(run / "imitator/checkpoint.pt")
