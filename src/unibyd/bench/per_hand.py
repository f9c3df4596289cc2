"""The report's view of an entry that trains one policy across several hands (the `mixed hands`
tasks, the `v_morph` ablation): the entry's SR / PE / OE are means over its hands, so a policy that
learned one hand and not the other reads as half-learned; `hand_table` gives each hand apart.

An entry keeps its hands' figures in `per_hand` (`bench.runner.run_entry`): one dict per hand, with
`task` (`<demo>/<hand>`) and `rl.evaluate.SUMMARY_KEYS`. Entries written before it was kept are
read from their run folder's `eval.json` (`tasks`)."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

from unibyd.bench.metrics import stat_cell
from unibyd.rl.evaluate import SUMMARY_KEYS


def hand_results(summary: dict[str, Any]) -> list[dict[str, Any]] | None:
    """Per hand (`task` and `SUMMARY_KEYS`) of an evaluation summary (`eval.json`) that covers
    several hands; None for one."""
    tasks = summary.get("tasks") or []
    if len(tasks) < 2:
        return None
    return [{"task": t["task"], **{k: t[k] for k in SUMMARY_KEYS if k in t}} for t in tasks]


def fill_per_hand(row: dict[str, Any], run_dir: Path) -> None:
    """Give `row` its `per_hand` from `run_dir/eval.json` where it has none and trains several hands."""
    if "per_hand" in row or "+" not in str(row.get("hand", "")):
        return
    try:
        found = hand_results(json.loads((run_dir / "eval.json").read_text()))
    except (OSError, ValueError):
        return
    if found is not None:
        row["per_hand"] = found


def hand_table(rows: list[dict[str, Any]], methods: list[str]) -> tuple[list[str], list[list[str]]]:
    """Header and rows, per (entry task, method in `methods`' order, hand): the hand's SR [%] (at 2 cm)
    for every seed, its SR, PE [cm], OE [deg] mean ± std over seeds (population std). Only the rows
    with `per_hand`; empty body when there are none."""
    by: dict[tuple[str, str, str], dict[int, dict[str, Any]]] = defaultdict(dict)
    for r in rows:
        for h in r.get("per_hand") or []:
            by[(r["task"], r["method"], h["task"])][int(r["seed"])] = h
    seeds = sorted({s for mine in by.values() for s in mine})
    header = ["task", "method", "hand", *(f"seed {s}" for s in seeds), "SR [%]", "PE [cm]", "OE [deg]"]
    body = []
    for (task, method, hand), mine in sorted(by.items(), key=lambda kv: (kv[0][0], methods.index(kv[0][1]), kv[0][2])):
        cells = []
        for s in seeds:
            h = mine.get(s)
            two = f" ({100 * h['SR_2cm']:.0f})" if h is not None and h.get("SR_2cm") is not None else ""
            cells.append("—" if h is None else f"{100 * h['SR']:.0f}{two}")
        stats = []
        for key, scale in (("SR", 100.0), ("PE_cm", 1.0), ("OE_deg", 1.0)):
            values = [scale * float(h[key]) for h in mine.values() if h.get(key) is not None]
            stats.append(stat_cell(values, key) if values else "—")
        body.append([task, method, hand.rsplit("/", 1)[-1], *cells, *stats])
    return header, body
