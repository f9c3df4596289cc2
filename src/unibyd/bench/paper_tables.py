"""The sweep's results in the paper's own table layout: a block of metric rows (SR, PE, OE, AS) per
hand group, one column per method, the best value of each row in bold.

- Table 1: the comparison (Retarget, ManipTrans-style, DexMachina-style, Only-RL, UniBYD);
- Table 2: the ablation ladder (base, +SE, +GR, +GR+LSC, UniBYD);
- the appendix ablations: UniBYD beside each of its one-mechanism removals;
- the appendix's sensitivity table (`sensitivity_table`): per hand group and hyperparameter, a row of
  SR and one of env steps to 80 % SR at -50 %, the default (UniBYD's own runs) and +50 %.

Each cell is, as in `report.group_table`, the mean over the group's tasks for each seed, then mean ±
std over seeds; `—` where the method has no run in the group (or, for AS, no `unibyd score`). A
table is written only where at least one of its methods other than UniBYD has a run.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from unibyd.bench.methods import SENSITIVITY
from unibyd.bench.metrics import mean_std
from unibyd.bench.report import per_seed, steps_cell

TABLES: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("table1", "Table 1: UniBYD against the baselines",
     ("retarget", "maniptrans", "dexmachina", "only_rl", "unibyd-paper", "unibyd")),
    ("table2", "Table 2: ablation of the shadow engine (SE), goal reward (GR) and LSC (the paper's methods exactly; "
     "UniBYD with our extensions beside)", ("base", "se", "gr", "gr_lsc", "se_gr", "unibyd-paper", "unibyd")),
    ("appendix", "Appendix: UniBYD with one mechanism removed",
     ("unibyd", "no_vmorph", "no_bound", "no_entropy", "no_anneal", "linear_support")),
)  # fmt: skip
"""(file stem, title, methods) of each table."""
LABELS = {"retarget": "Retarget", "maniptrans": "ManipTrans-style", "dexmachina": "DexMachina-style",
          "only_rl": "Only-RL", "base": "base", "se": "+SE", "gr": "+GR", "gr_lsc": "+GR+LSC", "se_gr": "+SE+GR",
          "unibyd-paper": "UniBYD (paper)", "unibyd": "UniBYD (ours)"}  # fmt: skip
"""Column heads as the paper writes them (other methods: their registry name)."""
ROWS = (("SR", 100.0, "SR ↑ (%)", max), ("PE_cm", 1.0, "PE ↓ (cm)", min), ("OE_deg", 1.0, "OE ↓ (°)", min),
        ("AS", 1.0, "AS ↑", max))  # fmt: skip
"""(row key, scale, label, which value is best)."""


def paper_table(rows: list[dict[str, Any]], methods: tuple[str, ...]) -> tuple[list[str], list[list[str]]] | None:
    """Header and body of one table in the paper's layout over `methods` (those with runs, in the
    given order), or None when no method of it but UniBYD has a run. Rows: hand group, metric, then
    `mean ± std` per method; the best mean of a row (over two or more methods) in bold."""
    from unibyd.bench.report import _ordered

    present = [m for m in methods if any(r["method"] == m for r in rows)]
    if not [m for m in present if m != "unibyd"]:
        return None
    groups = _ordered([r["group"] for r in rows if r["method"] in present])
    header = ["hand group", "metric", *(LABELS.get(m, m) for m in present)]
    body = []
    for g in groups:
        for key, scale, label, best in ROWS:
            values = [per_seed([r for r in rows if (r["method"], r["group"]) == (m, g)], key, scale) for m in present]
            body.append([g, label, *bold_cells(values, best)])
    return header, body


def bold_cells(values: list[list[float]], best: Callable[[list[float]], float]) -> list[str]:
    """One row's cells: `mean ± std` of each column's per-seed values (`—` where it has none), the
    `best` mean in bold where two or more columns have values (one alone has nothing to beat)."""
    stats = [mean_std(v) if v else None for v in values]
    means = [st[0] for st in stats if st is not None]
    top = best(means) if len(means) >= 2 else None
    cells = ["—" if st is None else "{:.2f} ± {:.2f}".format(*st) for st in stats]
    return [f"**{c}**" if st is not None and st[0] == top else c for c, st in zip(cells, stats, strict=True)]


SENSITIVITY_LABELS = {"t_decay": "SE decay horizon (T_decay)", "t_early": "goal reward start epoch (T_early)",
                      "t_entropy_decay": "entropy decay (T_entropy_decay)"}  # fmt: skip
"""Row heads of the sensitivity table, as the paper names the hyperparameters."""


def sensitivity_table(rows: list[dict[str, Any]]) -> tuple[list[str], list[list[str]]] | None:
    """The paper's sensitivity table: per hand group and hyperparameter of `methods.SENSITIVITY` that
    has a scaled run, a row of SR [%] (mean ± std over seeds, the highest of the row in bold) and a
    row of env steps to the first periodic SR >= 80 % (`report.steps_cell`), at 0.5x, UniBYD's own
    runs (the default) and 1.5x; `—` where a setting has no run. None without any scaled run."""
    from unibyd.bench.report import _ordered

    names = {f: (f"{f}_x0.5", "unibyd", f"{f}_x1.5") for f in SENSITIVITY}
    methods = {r["method"] for r in rows}
    scaled = [f for f in SENSITIVITY if {names[f][0], names[f][2]} & methods]
    if not scaled:
        return None
    runs_scaled = {m for f in scaled for m in names[f] if m != "unibyd"}
    header = ["hand group", "hyperparameter", "metric", "low (-50 %)", "default", "high (+50 %)"]
    body = []
    for g in _ordered([r["group"] for r in rows if r["method"] in runs_scaled]):
        for f in scaled:
            runs = [[r for r in rows if (r["method"], r["group"]) == (m, g)] for m in names[f]]
            srs = bold_cells([per_seed(mine, "SR", 100.0) for mine in runs], max)
            body.append([g, SENSITIVITY_LABELS[f], "SR ↑ (%)", *srs])
            body.append([g, SENSITIVITY_LABELS[f], "env steps to 80 % SR ↓",
                         *(steps_cell(mine) if mine else "—" for mine in runs)])  # fmt: skip
    return header, body


def paper_tables(rows: list[dict[str, Any]]) -> list[tuple[str, str, list[str], list[list[str]]]]:
    """(file stem, title, header, body) of each of `TABLES` the sweep has runs for, then the
    sensitivity table where a scaled run exists."""
    out = []
    for stem, title, methods in TABLES:
        table = paper_table(rows, methods)
        if table is not None:
            out.append((stem, title, *table))
    table = sensitivity_table(rows)
    if table is not None:
        out.append(("sensitivity", "Appendix: sensitivity of UniBYD to ±50 % of its schedule", *table))
    return out
