"""The sweep's progress line: the entries in flight and the epoch each has logged last."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from unibyd.bench.progress import describe, in_flight, last_epoch, watch


def _log(path: Path, epochs: range, torn: bool = False) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [json.dumps({"epoch": e, "pad": "x" * 3000}) for e in epochs]  # ~3 KB a line, as real ones
    path.write_text("\n".join(lines) + "\n" + ('{"epoch": 99, "pa' if torn else ""))


def test_last_epoch_reads_the_last_complete_line_from_the_end(tmp_path: Path) -> None:
    _log(tmp_path / "a.jsonl", range(1, 41), torn=True)  # 120 KB: only the tail is read
    assert last_epoch(tmp_path / "a.jsonl") == 40  # the torn line is skipped
    _log(tmp_path / "b.jsonl", range(0))
    assert last_epoch(tmp_path / "b.jsonl") is None and last_epoch(tmp_path / "missing.jsonl") is None


def test_in_flight_lists_unfinished_entries_and_a_first_stage(tmp_path: Path) -> None:
    runs = tmp_path / "runs" / "lift__panda"
    _log(runs / "base" / "seed0" / "metrics.jsonl", range(1, 6))  # finished: its JSON exists
    (runs / "base" / "seed0.json").write_text("{}")
    _log(runs / "base" / "seed1" / "metrics.jsonl", range(1, 13))
    _log(runs / "maniptrans" / "seed0" / "imitator" / "metrics.jsonl", range(1, 8))  # first stage
    (runs / "se" / "seed0").mkdir(parents=True)  # started, nothing logged yet
    assert in_flight(tmp_path) == [("base s1", 12), ("maniptrans s0 imitator", 7)]
    (runs / "maniptrans" / "seed0" / "imitator" / "done").write_text("")
    _log(runs / "maniptrans" / "seed0" / "metrics.jsonl", range(1, 3))  # second stage
    assert describe(tmp_path) == "base s1 ep 12, maniptrans s0 ep 2"
    assert describe(tmp_path / "nothing") == ""


def test_an_entry_whose_log_stopped_growing_is_not_in_flight(tmp_path: Path) -> None:
    runs = tmp_path / "runs" / "lift__panda"
    _log(runs / "base" / "seed0" / "metrics.jsonl", range(1, 6))
    _log(runs / "se" / "seed0" / "metrics.jsonl", range(1, 9))  # a killed sweep's entry, 20 min ago
    old = time.time() - 1200
    os.utime(runs / "se" / "seed0" / "metrics.jsonl", (old, old))
    assert in_flight(tmp_path) == [("base s0", 5)]
    assert in_flight(tmp_path, stale_after=1800) == [("base s0", 5), ("se s0", 8)]


def test_watch_reports_until_stopped(tmp_path: Path) -> None:
    _log(tmp_path / "runs" / "t" / "unibyd" / "seed0" / "metrics.jsonl", range(1, 4))
    seen: list[str] = []
    stop = watch(tmp_path, seen.append, every=0.01)
    deadline = time.monotonic() + 5.0
    while not seen and time.monotonic() < deadline:
        time.sleep(0.01)
    stop()
    assert seen and seen[0] == "unibyd s0 ep 3"
