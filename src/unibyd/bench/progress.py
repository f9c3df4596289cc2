"""How far a sweep's entries in flight have trained: read from their run folders, so it works for the
local pool and for Ray alike (the run folders are under `--out`, which every node sees).

An entry is in flight when its run folder `OUT/runs/<task>/<method>/seed<k>/` has a `metrics.jsonl`
and its JSON `seed<k>.json` is not written yet; a ManipTrans-style entry trains its hand-only
imitator first, in `seed<k>/imitator/`. An entry whose log has not grown for `STALE_AFTER` seconds
is not in flight: a sweep killed mid-entry leaves it so until a later sweep resumes it.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from pathlib import Path

TAIL_BYTES = 8192
"""How much of a `metrics.jsonl` is read from its end to find the last logged epoch (a line is ~2 KB)."""
STALE_AFTER = 900.0
"""Seconds without a new metrics line after which an entry counts as stopped, not in flight (an epoch
takes seconds; an entry's final evaluation a few minutes)."""


def last_epoch(metrics: Path) -> int | None:
    """The `epoch` of the last complete line of a `metrics.jsonl` (None: no complete line yet)."""
    try:
        with metrics.open("rb") as f:
            f.seek(0, 2)
            size = f.tell()
            f.seek(max(0, size - TAIL_BYTES))
            tail = f.read().decode(errors="replace")
    except OSError:
        return None
    for line in reversed(tail.splitlines()):
        try:
            return int(json.loads(line)["epoch"])
        except (ValueError, KeyError, TypeError):
            continue  # a torn last line, or the cut first one
    return None


def in_flight(out: Path, stale_after: float = STALE_AFTER) -> list[tuple[str, int]]:
    """(label, epoch) of each entry under `out` that is training now, label `<method> s<seed>` with
    ` imitator` while a two-stage entry trains its first stage; sorted by label. Entries whose log is
    older than `stale_after` seconds are left out (stopped, waiting to be resumed)."""
    found = []
    now = time.time()
    for run in sorted((out / "runs").glob("*/*/seed*")):
        if not run.is_dir() or run.with_suffix(".json").exists():
            continue
        label, metrics = f"{run.parent.name} s{run.name.removeprefix('seed')}", run / "metrics.jsonl"
        if not metrics.exists() and not (run / "imitator" / "done").exists():
            label, metrics = f"{label} imitator", run / "imitator" / "metrics.jsonl"
        epoch = last_epoch(metrics)
        if epoch is not None and now - metrics.stat().st_mtime <= stale_after:
            found.append((label, epoch))
    return found


def describe(out: Path) -> str:
    """One line for a progress bar: `base s0 ep 212, se s0 ep 204`, or '' when nothing trains."""
    return ", ".join(f"{label} ep {epoch}" for label, epoch in in_flight(out))


def watch(out: Path, show: Callable[[str], None], every: float = 15.0) -> Callable[[], None]:
    """Call `show(describe(out))` every `every` seconds in a daemon thread; returns its stop function."""
    stop = threading.Event()

    def loop() -> None:
        while not stop.wait(every):
            text = describe(out)
            if text:
                show(text)

    threading.Thread(target=loop, daemon=True, name="bench-progress").start()
    return stop.set
