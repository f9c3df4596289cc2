"""`unibyd bench --extend`: a finished entry that stopped at its budget trains on from its checkpoint."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import pytest

from unibyd.bench.runner import Budget, Paths, entry_path, extends, outgrown_entries, run_sweep
from unibyd.bench.suite import TaskSpec
from unibyd.errors import BenchError
from unibyd.rl.report import read_metrics

TINY = Budget(max_epochs=2, max_minutes=None, num_envs=4, eval_every=1, trials=2, t_decay=1.0, select_trials=2)
LIFT = TaskSpec("lift", "synth:lift", "parallel_gripper", "2-finger")


def test_extend_trains_a_capped_entry_on_from_its_checkpoint(tmp_path: Path) -> None:
    """2 epochs, then 4 with `extend`: the log keeps epochs 1-2 as they were and adds 3-4 (a resume,
    not a restart); without `extend`, or once extended, the entry is read back untouched."""
    (first,) = run_sweep([LIFT], ["base"], 1, tmp_path, TINY, Paths())
    path = entry_path(tmp_path, LIFT, "base", 0)
    log = read_metrics(path.with_suffix(""))
    longer = dataclasses.replace(TINY, max_epochs=4)
    stamp = path.stat().st_mtime_ns
    assert run_sweep([LIFT], ["base"], 1, tmp_path, longer, Paths()) == [first] and path.stat().st_mtime_ns == stamp
    assert outgrown_entries(tmp_path, [(LIFT, "base", 0, longer)]) == [path]  # what `unibyd bench` notes
    assert outgrown_entries(tmp_path, [(LIFT, "base", 0, TINY)]) == []
    (row,) = run_sweep([LIFT], ["base"], 1, tmp_path, longer, Paths(), extend=True)
    assert row["epochs"] == 4 and row["env_steps"] == 4 * TINY.num_envs * 32 and len(row["curve"]) == 4
    assert row["budget"]["max_epochs"] == 4
    (was,) = row["extended_from"]
    assert was["epochs"] == 2 and was["budget"]["max_epochs"] == 2
    assert all(was[k] == first[k] for k in ("SR", "SR_2cm", "PE_cm", "OE_deg", "lasted", "evaluated_epoch"))
    after = read_metrics(path.with_suffix(""))
    assert [m["epoch"] for m in after] == [1, 2, 3, 4] and after[:2] == log
    assert row["seconds"] > first["seconds"]  # both stints
    stamp = path.stat().st_mtime_ns
    assert run_sweep([LIFT], ["base"], 1, tmp_path, longer, Paths(), extend=True) == [row]
    assert path.stat().st_mtime_ns == stamp
    assert outgrown_entries(tmp_path, [(LIFT, "base", 0, longer)]) == []


def _row(method: str, epochs: int, minutes: float, budget: Budget, **more: Any) -> dict[str, Any]:
    recorded = json.loads(json.dumps(dataclasses.asdict(budget)))
    return {"task": "t", "method": method, "seed": 0, "budget": recorded, "epochs": epochs,
            "train_minutes": minutes, **more}  # fmt: skip


def test_extends_only_entries_stopped_at_a_cap_and_refuses_other_changes() -> None:
    b = Budget(max_epochs=500, max_minutes=45.0)
    at_epochs = _row("base", 500, 20.0, b)
    assert extends(at_epochs, dataclasses.replace(b, max_epochs=750))
    assert not extends(at_epochs, dataclasses.replace(b, max_minutes=90.0))  # no more epochs to train
    assert not extends(at_epochs, b)
    early = _row("unibyd", 300, 20.0, b)  # neither cap: the early stop ended it
    assert not extends(early, dataclasses.replace(b, max_epochs=750, max_minutes=90.0))
    at_minutes = _row("gr", 325, 45.2, b)
    assert extends(at_minutes, dataclasses.replace(b, max_minutes=60.0))
    assert extends(at_minutes, dataclasses.replace(b, max_minutes=None))
    assert not extends(at_minutes, dataclasses.replace(b, max_epochs=750))  # still no minutes left
    assert not extends(_row("retarget", 0, 0.0, b), dataclasses.replace(b, max_epochs=750))
    # ManipTrans-style resumes its residual stage: two thirds of the epochs (333 of 500), its own minutes
    residual = _row("maniptrans", 333, 25.0, b, imitator_minutes=8.0)
    assert extends(residual, dataclasses.replace(b, max_epochs=750))  # 500 residual epochs now
    assert not extends(_row("maniptrans", 300, 25.0, b, imitator_minutes=8.0), dataclasses.replace(b, max_epochs=750))
    with pytest.raises(BenchError, match="num_envs 64 -> 128"):
        extends(at_epochs, dataclasses.replace(b, max_epochs=750, num_envs=128))


def test_a_sweep_refuses_a_folder_of_protocol_1_entries(tmp_path) -> None:
    """An entry measured before issue 41 (no `protocol`: `best.pt` on 100 trials, the methods with our
    extensions) under a method name that now means the paper's method: a sweep into that folder
    stops with a message instead of reading it back beside protocol-2 entries."""
    from unibyd.bench.runner import PROTOCOL, settled_entries

    b = Budget(max_epochs=500, max_minutes=45.0)
    path = entry_path(tmp_path, LIFT, "base", 0)
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps(_row("base", 500, 20.0, b)))
    with pytest.raises(BenchError, match="protocol 1"):
        settled_entries(tmp_path, [(LIFT, "base", 0, b)])
    path.write_text(json.dumps(_row("base", 500, 20.0, b, protocol=PROTOCOL)))
    assert settled_entries(tmp_path, [(LIFT, "base", 0, b)]) == {(LIFT, "base", 0): path}
