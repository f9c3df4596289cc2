"""The report's view of single seeds: where a method's outcome is bimodal across seeds (a race
against the budget: an entry crosses the SR bar before the last epoch or scores near 0), mean ± std
hides it, so `seed_table` gives every seed's SR and the epoch its periodic evaluation first reached
80 %; `compute_summary` the training time the sweep took (what sizing a tier needs)."""

from __future__ import annotations

from collections import defaultdict
from typing import Any

from unibyd.bench.metrics import first_at_goal


def first_crossing(row: dict[str, Any]) -> int | None:
    """The first epoch whose periodic evaluation SR reached `SR_GOAL` (a two-stage entry's: of its
    second stage), None if none did or the entry has no curve."""
    m = first_at_goal(row.get("curve") or [])
    return None if m is None else int(m["epoch"])


def seed_cell(row: dict[str, Any]) -> str:
    """`SR (SR at 2 cm), epoch` in percent, e.g. `99 (97), 300`; `never` when it did not cross,
    nothing after the comma for an entry that did not train (no curve). An extended entry
    (`unibyd bench --extend`) adds its SR and epochs before, e.g. `99 (99), 575; 0 at 500 -> 750 ep`."""
    text = f"{100 * row['SR']:.0f}" + (f" ({100 * row['SR_2cm']:.0f})" if row.get("SR_2cm") is not None else "")
    if not row.get("curve"):
        return text
    epoch = first_crossing(row)
    text = f"{text}, {'never' if epoch is None else epoch}"
    if row.get("extended_from"):
        first = row["extended_from"][0]
        text += f"; {100 * first['SR']:.0f} at {first['epochs']} -> {row['epochs']} ep"
    return text


def seed_table(rows: list[dict[str, Any]], tasks: list[str], methods: list[str]) -> tuple[list[str], list[list[str]]]:
    """Header and rows: per (task, method), in the order of `tasks` and `methods`, each seed's
    `seed_cell` and how many of its trained seeds crossed 80 % (`—` for a seed not run)."""
    seeds = sorted({int(r["seed"]) for r in rows})
    by: dict[tuple[str, str], dict[int, dict[str, Any]]] = defaultdict(dict)
    for r in rows:
        by[(r["task"], r["method"])][int(r["seed"])] = r
    header = ["task", "method", *(f"seed {s}" for s in seeds), "crossed 80 %"]
    body = []
    for (task, method), mine in sorted(by.items(), key=lambda kv: (tasks.index(kv[0][0]), methods.index(kv[0][1]))):
        cells = [seed_cell(mine[s]) if s in mine else "—" for s in seeds]
        trained = [r for r in mine.values() if r.get("curve")]
        crossed = f"{sum(first_crossing(r) is not None for r in trained)}/{len(trained)}" if trained else "—"
        body.append([task, method, *cells, crossed])
    return header, body


def compute_summary(rows: list[dict[str, Any]]) -> str:
    """One sentence: trained entries, their summed training time [h] and the range per entry [min]
    (`train_minutes`: a resumed entry's whole training, a two-stage entry's both stages)."""
    minutes = [float(r["train_minutes"]) for r in rows if r.get("train_minutes")]
    if not minutes:
        return "No entry trained."
    total, mean = sum(minutes), sum(minutes) / len(minutes)
    return (f"{len(minutes)} trained entries, {total / 60:.1f} h of training in all "
            f"({min(minutes):.1f}-{max(minutes):.1f} min each, {mean:.1f} on average).")  # fmt: skip
