"""The sweep as one row per entry, and its per-group SR beside the paper's Table 1 and 2.

- `entry_table`: one row per task x hand x method x seed (`results_entries.csv`): task, category,
  group, hand, method, seed, SR [0-1], SR at 2 cm [0-1], PE [cm], OE [deg], env steps, minutes (the
  entry's wall time: training, evaluation and, for a replay, the replay), then the evaluation
  protocol and its trials, so a row can be checked against `bench.runner.PROTOCOL`.
- `paper_sr_table`: per hand group, the measured SR [%] of UniBYD (ours and the paper's method
  exactly), Retarget and `base` (per seed the mean over the group's tasks, then mean ± std over
  seeds, as every table of `bench.report`) beside the paper's reported figure (`PAPER_SR`: Table 1
  for UniBYD and Retarget, Table 2 for base); the last column says whether the paper's bar holds
  for the group: UniBYD's mean SR at or above the paper's and above Retarget's and base's.
"""

from __future__ import annotations

from typing import Any

from unibyd.bench.metrics import mean_std

PAPER_SR: dict[str, dict[str, float]] = {
    "2-finger": {"unibyd": 78.13, "retarget": 12.27, "base": 24.94},
    "3-finger": {"unibyd": 71.81, "retarget": 4.36, "base": 19.56},
    "5-finger": {"unibyd": 85.67, "retarget": 5.68, "base": 13.56},
    "5-finger two hands": {"unibyd": 57.67, "retarget": 2.10, "base": 33.46},
}
"""The paper's SR [%] per hand group: UniBYD and Retarget from its Table 1, base from its Table 2."""

ENTRY_COLUMNS = ("task", "category", "group", "hand", "method", "seed", "sr", "sr_2cm", "pe_cm", "oe_deg",
                 "env_steps", "minutes", "protocol", "trials")  # fmt: skip
_KEYS = {"sr": "SR", "sr_2cm": "SR_2cm", "pe_cm": "PE_cm", "oe_deg": "OE_deg"}


def _cell(value: Any) -> str:
    if value is None:
        return ""
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def entry_table(rows: list[dict[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """Header (`ENTRY_COLUMNS`) and one line per entry, sorted by group, task, method, seed; an empty
    cell where an entry lacks a value (JSONs written before SR at 2 cm was kept)."""
    from unibyd.bench.report import _ordered

    groups, methods = _ordered([r["group"] for r in rows]), _ordered([r["method"] for r in rows])
    body = []
    for r in sorted(rows, key=lambda r: (groups.index(r["group"]), r["task"], methods.index(r["method"]),
                                         int(r["seed"]))):  # fmt: skip
        seconds = r.get("seconds")
        values = {c: r.get(_KEYS.get(c, c)) for c in ENTRY_COLUMNS} | {
            "minutes": None if seconds is None else float(seconds) / 60.0,
            "protocol": r.get("protocol", 1),
            "env_steps": None if r.get("env_steps") is None else float(r["env_steps"]),
        }
        body.append([_cell(values[c]) for c in ENTRY_COLUMNS])
    return list(ENTRY_COLUMNS), body


def paper_sr_table(rows: list[dict[str, Any]]) -> tuple[list[str], list[list[str]]] | None:
    """Header and rows of the per-group comparison with the paper (see the module), for the paper's
    groups that have a UniBYD, Retarget or base run; None when none has."""
    from unibyd.bench.report import per_seed

    methods = (("unibyd", "UniBYD (ours)"), ("unibyd-paper", "UniBYD (paper's method)"), ("retarget", "Retarget"),
               ("base", "base"))  # fmt: skip
    names = {m for m, _ in methods}
    header = ["hand group", "paper: UniBYD", *(f"{label} measured" for _, label in methods[:2]),
              "paper: Retarget", "Retarget measured", "paper: base", "base measured", "bar"]  # fmt: skip
    body = []
    for group, paper in PAPER_SR.items():
        mine = [r for r in rows if r["group"] == group and r["method"] in names]
        if not mine:
            continue
        sr = {m: per_seed([r for r in mine if r["method"] == m], "SR", 100.0) for m, _ in methods}
        cell = {m: "—" if not v else "{:.1f} ± {:.1f} ({} seeds)".format(*mean_std(v), len(v)) for m, v in sr.items()}
        body.append([group, f"{paper['unibyd']:.2f}", cell["unibyd"], cell["unibyd-paper"], f"{paper['retarget']:.2f}",
                     cell["retarget"], f"{paper['base']:.2f}", cell["base"], _bar(sr, paper["unibyd"])])  # fmt: skip
    return (header, body) if body else None


def _bar(sr: dict[str, list[float]], paper: float) -> str:
    """`met` where UniBYD's (ours) mean SR is at or above the paper's and above Retarget's and base's
    measured means, `not met (...)` naming what fails, `—` without a UniBYD run or without both others."""
    if not sr["unibyd"]:
        return "—"
    ours = mean_std(sr["unibyd"])[0]
    fails = [f"below the paper's {paper:.2f}"] if ours < paper else []
    for m in ("retarget", "base"):
        if not sr[m]:
            return "—" if not fails else f"not met ({'; '.join(fails)}; no {m} run)"
        if ours <= mean_std(sr[m])[0]:
            fails.append(f"not above {m}")
    return "met" if not fails else f"not met ({'; '.join(fails)})"
