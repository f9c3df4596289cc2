"""`unibyd bench --dry-run`: the entries a sweep would run, what each one's inputs lack, and an
estimate of its hours on this machine, before anything runs.

The estimate of an entry is its wall time (training, periodic and final evaluations) at the speed
of the entries already finished in the sweep's folder: seconds per epoch of the same task (the
median), else of any task there, else `SECONDS_PER_EPOCH` (measured here), times the budget's epochs,
capped by its minutes; an entry without training (Retarget) takes the median of those finished, else
`RETARGET_SECONDS`. It is an upper bound for methods that stop early (the paper's early stop ends
most paper-form runs after 150-260 epochs).
"""

from __future__ import annotations

import dataclasses
import json
import statistics
from pathlib import Path
from typing import Any

from unibyd.bench.methods import METHODS
from unibyd.bench.runner import Budget, Paths
from unibyd.bench.suite import TaskSpec, Tier

SECONDS_PER_EPOCH: dict[Tier, float] = {"smoke": 4.8, "dev": 2.4, "full": 2.4}
"""Wall seconds per epoch of an entry where no finished one says better: measured on a 2-core
machine with 2 workers (docs/results.md, protocol 2: the smoke tier's UniBYD 8.0 min for 100 epochs,
the dev Panda's 25.7 min for 750 epochs, plus their 1,000-trial evaluations)."""

RETARGET_SECONDS = 60.0
"""An entry without training (its 1,000 evaluation trials) where none finished says better."""


@dataclasses.dataclass(frozen=True)
class Planned:
    """One entry a sweep would run, its estimated wall time [s] and where the estimate comes from."""

    task: TaskSpec
    method: str
    seed: int
    budget: Budget
    seconds: float
    basis: str


def _finished(out: Path) -> list[dict[str, Any]]:
    rows = []
    for path in sorted((out / "runs").glob("*/*/seed*.json")):
        try:
            rows.append(json.loads(path.read_text()))
        except (OSError, json.JSONDecodeError):
            continue  # a file being written: the sweep itself will say
    return rows


def estimate(jobs: list[tuple[TaskSpec, str, int, Budget]], out: Path, tier: Tier) -> list[Planned]:
    """Each of `jobs` (task, method, seed, budget) with its estimated wall time."""
    rows = [r for r in _finished(out) if r.get("seconds")]
    trained = [r for r in rows if r.get("epochs")]
    replays = [r["seconds"] for r in rows if not r.get("epochs")]
    planned = []
    for task, method, seed, budget in jobs:
        if METHODS[method].config is None:
            seconds = statistics.median(replays) if replays else RETARGET_SECONDS
            basis = f"{len(replays)} finished replays" if replays else "default"
        else:
            same = [r["seconds"] / r["epochs"] for r in trained if r["task"] == task.name]
            pool = same or [r["seconds"] / r["epochs"] for r in trained]
            rate = statistics.median(pool) if pool else SECONDS_PER_EPOCH[tier]
            basis = f"{len(pool)} finished {'on this task' if same else 'entries'}" if pool else "default"
            seconds = rate * budget.max_epochs
            if budget.max_minutes is not None:
                seconds = min(seconds, budget.max_minutes * 60.0)
        planned.append(Planned(task, method, seed, budget, seconds, basis))
    return planned


def missing_inputs(tasks: list[TaskSpec], paths: Paths) -> list[str]:
    """What the tasks' inputs lack: a GRAB sequence not in `--data`, a hand file not in `--hands-dir`."""
    problems = []
    for task in tasks:
        kind, name = task.demo.split(":", 1)
        if kind == "grab":
            if paths.data is None:
                problems.append(f"{task.name}: needs GRAB data (--data DIR with {name}.npz)")
            elif not (paths.data / f"{name}.npz").exists():
                problems.append(f"{task.name}: no {paths.data / f'{name}.npz'}")
        for hand in task.hands:
            if "/" not in hand:
                continue  # a built-in hand
            if paths.hands is None:
                problems.append(f"{task.name}: needs the robot hands folder (--hands-dir DIR with {hand})")
            elif not (paths.hands / hand).exists():
                problems.append(f"{task.name}: no {paths.hands / hand}")
    return sorted(set(problems))


def plan_text(planned: list[Planned], skipped: int, workers: int, problems: list[str], out: Path) -> str:
    """The dry run's listing: each entry to run with its budget and estimate, then the totals."""
    lines = [f"{'task':44s} {'method':34s} {'seed':>4s} {'epochs':>6s} {'min cap':>7s} {'est. min':>8s}  basis"]
    for p in planned:
        cap = "-" if p.budget.max_minutes is None else f"{p.budget.max_minutes:.0f}"
        epochs = 0 if METHODS[p.method].config is None else p.budget.max_epochs
        lines.append(
            f"{p.task.name:44s} {p.method:34s} {p.seed:4d} {epochs:6d} {cap:>7s} {p.seconds / 60:8.1f}  {p.basis}"
        )
    total = sum(p.seconds for p in planned)
    lines.append(f"\n{len(planned)} entries to run, {skipped} finished in {out} (skipped); about "
                 f"{total / 3600 / max(workers, 1):.1f} h with {workers} worker(s) ({total / 3600:.1f} entry-hours), "
                 "an upper bound where a method stops early")  # fmt: skip
    if problems:
        lines.append("\nmissing inputs (the sweep would stop at these tasks):")
        lines += [f"  {p}" for p in problems]
    return "\n".join(lines)
