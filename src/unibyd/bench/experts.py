"""Can each task's expert pass its own tests? The first check of every failing task (issue 42).

A task whose expert, with the shadow engine at full strength (β = 1: the expert's actions and the
object's full support), cannot pass the training episode's failure test is not learnable as set up:
the imitation phase trains on fragments of the window. Per task (`check_task`), from the same start
frames (every `stride`-th frame up to the training's last start, `_Group.last_start`):

- `train`: the training test at β = 1 (the method's first-epoch schedule: strict phase, `S(0)`),
  zero policy actions (at β = 1 the expert's own are applied); the share of episodes that reach the
  window's end, the median share of its remaining window an episode lasts, and the share of episodes
  each failure criterion ends (several may end one);
- `goal`: the expert with full support (β = 1) under the goal phase's training test at `S = 1` (the
  object test and the contact count; the evaluation schedule neither blends nor supports), counted a
  success only where PE <= 3 cm and OE <= 30 deg also held at every step; and what ends its episodes;
- `replay`: the evaluation's test on the expert's actions without support (the Retarget baseline's
  physics replay).

`verdict`: `ok` where at least half the training episodes at β = 1 succeed, else `expert fails its
training test`.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import torch

LEARNABLE = 0.5
"""The share of training episodes at β = 1 that must reach the window's end for `ok`."""


def _episodes(env: Any, starts: torch.Tensor, schedule: Any, expert: bool) -> dict[str, Any]:
    """Each start's first episode under `schedule`, with zero policy actions (`expert`: the expert's
    own): the share that succeed, the share that succeed with PE <= 3 cm and OE <= 30 deg at every
    step (`within`), the median share of the remaining window the episodes last, and per failure
    criterion the share of episodes it ended."""
    from unibyd.bench.metrics import POS_TOL_M, ROT_TOL_RAD
    from unibyd.mdp.env import first_episodes

    env.schedule = schedule
    env.reset_at(starts)
    n = len(starts)
    within = torch.ones(n, dtype=torch.bool)

    def track(out: Any, alive: torch.Tensor) -> None:
        within.logical_and_(~alive | ((out.pe <= POS_TOL_M) & (out.oe <= ROT_TOL_RAD)))

    failures: dict[str, int] = {}
    act = (lambda e: e.expert_action()) if expert else None
    ok, _, length = first_episodes(env, act, failures=failures, on_step=track)
    window = (env.groups[0].t_max - 1 - starts).clamp_min(1).double()
    return {"success": float(ok.double().mean()), "within": float((ok & within).double().mean()),
            "lasted": float((length.double() / window).clamp(max=1.0).median()),
            "failures": {k: v / n for k, v in sorted(failures.items(), key=lambda kv: -kv[1]) if v}}  # fmt: skip


def check_task(task: Any, cfg: Any, stride: int = 6, max_starts: int = 48) -> dict[str, Any]:
    """The three checks of the module docstring on one `Task` under the training config `cfg`
    (`TrainConfig`: its env and curriculum), from every `stride`-th frame, the stride widened to keep
    at most `max_starts` starts; a JSON-ready dict (shares in [0, 1])."""
    from unibyd.mdp.curriculum import Curriculum, Schedule
    from unibyd.mdp.env import TaskVecEnv

    if stride < 1:
        raise ValueError(f"stride must be a positive number of frames, got {stride}")
    probe = TaskVecEnv([task], 1, cfg.env, nthread=1)
    last = probe.groups[0].last_start
    probe.close()
    stride = max(stride, -(-(last + 1) // max_starts))
    starts = torch.arange(0, last + 1, stride)
    env = TaskVecEnv([task], len(starts), cfg.env, nthread=cfg.nthread)
    try:
        first = dataclasses.replace(Curriculum(cfg.curriculum).schedule(), beta=1.0)
        train = _episodes(env, starts, first, expert=False)
        # the evaluation schedule neither blends nor supports: the goal phase's training test at S = 1,
        # with the paper's 3 cm / 30 deg test at every step on top
        goal = _episodes(env, starts, dataclasses.replace(first, strict=False, scale=1.0), expert=False)
        replay = _episodes(env, starts, Schedule.evaluation(), expert=True)
    finally:
        env.close()
    return {"task": task.name, "frames": task.num_frames, "starts": len(starts), "stride": stride, "train": train,
            "goal": goal, "replay": replay,
            "verdict": "ok" if train["success"] >= LEARNABLE else "expert fails its training test"}  # fmt: skip


def check_table(rows: list[dict[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """Header and lines (percentages) of the checks' table; the two most frequent failure causes."""
    header = ["task", "group", "frames", "starts", "train β=1 succeed [%]", "train lasted [% of window]",
              "what ends them [% of episodes]", "goal phase β=1 within 3 cm/30° [%]", "what ends those",
              "replay [%]", "verdict"]  # fmt: skip
    body = []
    for r in rows:
        body.append([r["task"], r.get("group", ""), str(r["frames"]), str(r["starts"]),
                     f"{100 * r['train']['success']:.0f}", f"{100 * r['train']['lasted']:.0f}", _causes(r["train"]),
                     f"{100 * r['goal']['within']:.0f}", _causes(r["goal"]), f"{100 * r['replay']['success']:.0f}",
                     r["verdict"]])  # fmt: skip
    return header, body


def _causes(check: dict[str, Any]) -> str:
    """The two most frequent failure criteria of a check and their shares of its episodes [%]."""
    return ", ".join(f"{k} {100 * v:.0f}" for k, v in list(check["failures"].items())[:2]) or "—"


def summary_line(rows: list[dict[str, Any]]) -> str:
    """`k of n tasks: the expert fails its training test at β = 1 (...)`; a task met twice (a hand of
    a mixed-hand entry is also a task of its own group) counts once."""
    first: dict[str, dict[str, Any]] = {}
    for r in rows:
        first.setdefault(r["task"], r)
    rows = list(first.values())
    bad = [r["task"] for r in rows if r["verdict"] != "ok"]
    share = np.mean([r["train"]["success"] for r in rows]) if rows else 0.0
    return (f"{len(bad)} of {len(rows)} tasks: the expert fails its own training test at β = 1 "
            f"(mean success {100 * share:.0f} %){': ' + ', '.join(bad) if bad else ''}")  # fmt: skip
