"""`unibyd bench report DIR`: the sweep's JSONs as the paper's tables and training curves.

The paper's Tables 1 and 2 and the appendix ablations in its own layout (`bench.paper_tables`:
metric rows per hand group, a column per method; `results_table1.csv`, `results_table2.csv`,
`results_appendix.csv`; the sensitivity table, hyperparameters x low / default / high,
`results_sensitivity.csv`); then one row per method, per hand group SR [%] / PE [cm] / OE [deg], each
the mean over the group's tasks of a seed, then mean +- std over seeds, plus env steps to 80 % SR
(`results.csv`); per task the same over seeds (`results_tasks.csv`); every seed's SR and first
epoch at 80 % (`results_seeds.csv`, `bench.seeds`), with the sweep's summed training time; for the
entries that train one policy across several hands, each hand apart (`results_hands.csv`,
`bench.per_hand`); one row per entry (`results_entries.csv`) and UniBYD, Retarget and base per
hand group beside the paper's SR (`results_paper_sr.csv`, `bench.full_tier`). Written with
`results.md` and, per task, its training curves (`bench.curves`: periodic evaluation SR and training
episode length over env steps and minutes, per method and per seed).
AS (`unibyd score` on an entry's run folder, `OUT/runs/<task>/<method>/seed<k>/`) where it was
computed, `—` where not.
"""

from __future__ import annotations

import csv
import io
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from unibyd.bench.metrics import stat_cell
from unibyd.bench.per_hand import fill_per_hand, hand_table
from unibyd.errors import BenchError
from unibyd.fileio import atomic_write
from unibyd.score.adaptation import read_as

METRICS = (("SR", 100.0, "SR [%]"), ("PE_cm", 1.0, "PE [cm]"), ("OE_deg", 1.0, "OE [deg]"))
TASK_METRICS = (
    METRICS[0],
    ("SR_2cm", 100.0, "SR at 2 cm [%]"),
    *METRICS[1:],
    ("lasted", 100.0, "lasted [% of window]"),
)
"""The per-task table adds SR at ManipTrans's 2 cm gate (a policy can pass the paper's 3 cm test in
every trial with an object error above 2 cm at some step of each) and how much of the window the
trials lasted (where SR is 0, how far a method gets; `—` for entries written before it was kept)."""


def load_rows(out: Path) -> list[dict[str, Any]]:
    """Every entry JSON under `out/runs` (unreadable files skipped)."""
    rows = []
    for path in sorted((out / "runs").glob("*/*/seed*.json")):
        try:
            row = json.loads(path.read_text())
        except ValueError:
            continue
        row.setdefault("AS", read_as(path.with_suffix("")))  # `unibyd score` on the entry's run folder
        fill_per_hand(row, path.with_suffix(""))
        rows.append(row)
    return rows


def as_cell(rows: list[dict[str, Any]]) -> str:
    """The mean AS of the runs that have one and how many do, or `—` (AS is never filled in)."""
    values = [float(r["AS"]) for r in rows if r.get("AS") is not None]
    return f"{np.mean(values):.1f} ({len(values)}/{len(rows)} runs)" if values else "—"


def _ordered(values: list[str]) -> list[str]:
    """Distinct values: methods in the registry's order, hand groups in the paper's (`GROUP_ORDER`),
    anything else as first seen."""
    from unibyd.bench.methods import METHODS
    from unibyd.bench.suite import GROUP_ORDER

    order = [*METHODS, *GROUP_ORDER]
    seen = list(dict.fromkeys(values))
    return sorted(seen, key=lambda v: (order.index(v) if v in order else len(order), seen.index(v)))


def per_seed(rows: list[dict[str, Any]], key: str, scale: float = 1.0) -> list[float]:
    """One method's runs in one group: for each seed the mean of `scale * row[key]` over its tasks
    (runs without the value left out; a seed with none gives nothing), in seed order."""
    by_seed: dict[int, list[float]] = defaultdict(list)
    for r in rows:
        if r.get(key) is not None:
            by_seed[int(r["seed"])].append(scale * float(r[key]))
    return [float(np.mean(v)) for _, v in sorted(by_seed.items())]


def steps_cell(rows: list[dict[str, Any]]) -> str:
    """The mean env steps to the first periodic SR >= 80 % of the runs that got there, and how many
    did (`3.07e+05 (2/3 runs)`), or `never (0/3)`."""
    reached = [r["steps_to_sr"] for r in rows if r.get("steps_to_sr") is not None]
    return f"{np.mean(reached):.3g} ({len(reached)}/{len(rows)} runs)" if reached else f"never (0/{len(rows)})"


def group_table(rows: list[dict[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the methods x groups table (strings, `mean ± std`)."""
    groups = _ordered([r["group"] for r in rows])
    methods = _ordered([r["method"] for r in rows])
    header = ["method"] + [f"{g} {label}" for g in groups for _, _, label in METRICS]
    header += ["env steps to 80 % SR", "AS (0-10)"]
    body = []
    for m in methods:
        line = [m]
        for g in groups:
            mine = [r for r in rows if (r["method"], r["group"]) == (m, g)]
            for key, scale, _ in METRICS:
                values = per_seed(mine, key, scale)  # per seed the mean over the group's tasks
                line.append(stat_cell(values, key) if values else "—")
        line.append(steps_cell([r for r in rows if r["method"] == m]))
        line.append(as_cell([r for r in rows if r["method"] == m]))
        body.append(line)
    return header, body


def task_table(rows: list[dict[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """The same task across methods (and hands): SR, SR at 2 cm, PE, OE mean ± std over seeds (`—` where
    an entry lacks the value: JSONs written before SR at 2 cm was recorded), and the mean epochs and
    minutes trained (a tier can give a task its own budget)."""
    by: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        by[(r["task"], r["method"])].append(r)
    header = ["task", "method", "seeds", *(label for _, _, label in TASK_METRICS), "AS (0-10)", "epochs",
              "train [min]"]  # fmt: skip
    body = []
    methods, groups = _ordered([m for _, m in by]), _ordered([r["group"] for r in rows])

    def order(kv: tuple[tuple[str, str], list[dict[str, Any]]]) -> tuple[str, int, str, int]:
        (task, method), rs = kv  # one demo's tasks together, its hands in group order, then methods
        return rs[0].get("demo", task), groups.index(rs[0]["group"]), task, methods.index(method)

    for (task, method), rs in sorted(by.items(), key=order):
        line = [task, method, str(len(rs))]
        for key, scale, _ in TASK_METRICS:
            if all(key in r for r in rs):
                line.append(stat_cell([scale * r[key] for r in rs], key))
            else:
                line.append("—")
        line.append(as_cell(rs))
        for key, fmt in (("epochs", "{:.0f}"), ("train_minutes", "{:.1f}")):  # the budget each entry used
            line.append(fmt.format(np.mean([r[key] for r in rs])) if all(key in r for r in rs) else "—")
        body.append(line)
    return header, body


def selected_table(rows: list[dict[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """The entries' SR (the policy training ended with) beside the SR of `best.pt`, the checkpoint
    chosen on validation trials (`selected`, a label, never the entry's SR), mean ± std over seeds,
    per task and method; only entries that kept a `best.pt`."""
    by: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        if r.get("selected"):
            by[(r["task"], r["method"])].append(r)
    header = ["task", "method", "seeds", "SR, last [%]", "SR, best.pt [%]", "best.pt's epochs", "chosen on"]
    body = [[task, method, str(len(rs)), stat_cell([100 * r["SR"] for r in rs], "SR"),
             stat_cell([100 * r["selected"]["SR"] for r in rs], "SR"),
             ", ".join(str(r["selected"]["epoch"]) for r in rs),
             ", ".join(r["selected"].get("chosen_on", "validation") for r in rs)]
            for (task, method), rs in by.items()]  # fmt: skip
    return header, body


def protocol_note(rows: list[dict[str, Any]]) -> str:
    """A warning when some entries were measured under an earlier evaluation protocol
    (`bench.runner.PROTOCOL`), whose figures are not comparable with the current one's."""
    from unibyd.bench.runner import PROTOCOL

    old = [r for r in rows if r.get("protocol", 1) != PROTOCOL]
    if not old:
        return f"All entries: evaluation protocol {PROTOCOL} (the last checkpoint on 1,000 perturbed trials).\n\n"
    return (f"**{len(old)} of {len(rows)} entries were measured under an earlier evaluation protocol** "
            f"(protocol 1: `best.pt` on 100 trials with <= 5 mm / 5 deg start offsets, our extensions in every "
            f"method); their figures are not comparable with protocol {PROTOCOL}'s.\n\n")  # fmt: skip


def publish(report: Path, dest: Path) -> Path:
    """Copy a report's CSVs, its tables (`results.md` without figures or curve headings, as
    `tables.md`) and its entries' JSONs (`runs/<task>/<method>/seed<k>.json`, without the run folders)
    into `dest`; returns `dest / "tables.md"`. `dest` is then a benchmark folder of its own: `unibyd
    bench report DEST` rebuilds the tables, and copying its `runs/` into a sweep's `--out` resumes
    the sweep where it was published."""
    dest.mkdir(parents=True, exist_ok=True)
    for table in sorted(report.parent.glob("results*.csv")):
        atomic_write(dest / table.name, table.read_bytes())
    for entry in sorted((report.parent / "runs").glob("*/*/seed*.json")):
        target = dest / entry.relative_to(report.parent)
        target.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(target, entry.read_bytes())
    keep = [line for line in report.read_text().splitlines()
            if not line.startswith(("![", "### Training curves", "### Rollouts"))]  # fmt: skip
    text = "\n".join(keep).replace("\n\n\n", "\n\n") + "\n"
    atomic_write(
        dest / "tables.md",
        f"<!-- written by `unibyd bench report {report.parent} --publish {dest}` -->\n{text}".encode(),
    )
    return dest / "tables.md"


def markdown(header: list[str], body: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in body]) + "\n"


def _csv(header: list[str], body: list[list[str]]) -> bytes:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(header)
    w.writerows(body)
    return buf.getvalue().encode()


def epoch_figures(out: Path, rows: list[dict[str, Any]]) -> list[tuple[str, Path]]:
    """The epoch figure (`bench.epochs`) of every trained entry with snapshots, into `out/figures/`;
    (entry label, PNG path) each. Figures newer than their run's last checkpoint are kept."""
    from unibyd.bench.epochs import epoch_figure, snapshot_paths

    made = []
    for r in rows:
        run_dir = out / "runs" / r["task"].replace("/", "__") / r["method"] / f"seed{r['seed']}"
        snaps = snapshot_paths(run_dir)
        if not snaps:
            continue
        stem = out / "figures" / f"{r['task'].replace('/', '__')}__{r['method']}__seed{r['seed']}_epochs"
        png = stem.with_suffix(".png")
        if not png.exists() or png.stat().st_mtime < max(p.stat().st_mtime for _, p in snaps):
            epoch_figure(run_dir, stem)
        made.append((f"{r['task']} · {r['method']} · seed {r['seed']}", png))
    return made


def write_report(out: Path, videos: bool = False) -> Path:
    """Tables (markdown + CSV) and curves of the sweep in `out`, and with `videos` the rollouts at the
    snapshot epochs (`epoch_figures`); returns `out/results.md`."""
    rows = load_rows(out)
    if not rows:
        raise BenchError(f"no benchmark results under {out / 'runs'}")
    gh, gb = group_table(rows)
    th, tb = task_table(rows)
    atomic_write(out / "results.csv", _csv(gh, gb))
    atomic_write(out / "results_tasks.csv", _csv(th, tb))
    from unibyd.bench.curves import plot_curves

    methods = _ordered([r["method"] for r in rows])
    curves = plot_curves(rows, out / "figures", methods)
    mech = "\n".join(f"- `{m}`: {next(r['mechanism'] for r in rows if r['method'] == m)}"
                     for m in _ordered([r["method"] for r in rows]))  # fmt: skip
    from unibyd.bench.paper_tables import paper_tables

    tables = paper_tables(rows)
    for stem, _, h, b in tables:
        atomic_write(out / f"results_{stem}.csv", _csv(h, b))
    paper = "".join(f"## {title}\n\n{markdown(h, b)}\n" for _, title, h, b in tables)
    from unibyd.bench.seeds import compute_summary, seed_table

    sh, sb = seed_table(rows, list(dict.fromkeys(line[0] for line in tb)), methods)
    atomic_write(out / "results_seeds.csv", _csv(sh, sb))
    text = (f"# Benchmark: {len(rows)} runs\n\n{protocol_note(rows)}{compute_summary(rows)}\n\n"
            f"Methods:\n{mech}\n\n{paper}"
            f"## Every method by hand group (mean ± std over seeds)\n\n"
            f"{markdown(gh, gb)}\n## By task\n\n{markdown(th, tb)}\n"
            f"## Per seed: SR [%] (at 2 cm), first epoch whose periodic SR reached 80 %\n\n"
            f"{markdown(sh, sb)}")  # fmt: skip
    from unibyd.bench.full_tier import entry_table, paper_sr_table

    atomic_write(out / "results_entries.csv", _csv(*entry_table(rows)))
    if (beside := paper_sr_table(rows)) is not None:
        atomic_write(out / "results_paper_sr.csv", _csv(*beside))
        text += ("\n## SR [%] per hand group beside the paper's (Table 1; base: Table 2); bar: UniBYD (ours) at or "
                 f"above the paper's and above Retarget and base\n\n{markdown(*beside)}")  # fmt: skip
    eh, eb = selected_table(rows)
    if eb:
        atomic_write(out / "results_selected.csv", _csv(eh, eb))
        text += ("\n## Beside it, labelled: best.pt (chosen on validation trials when training ended, or by the "
                 "periodic checks where fewer than two checkpoints were kept)\n\n"
                 f"{markdown(eh, eb)}")  # fmt: skip
    hh, hb = hand_table(rows, methods)
    if hb:  # one policy across several hands: each hand apart
        atomic_write(out / "results_hands.csv", _csv(hh, hb))
        text += f"\n## Each hand of the mixed-hand entries: SR [%] (at 2 cm) per seed, mean ± std\n\n{markdown(hh, hb)}"
    for task, overview, seeds in curves:
        text += (f"\n### Training curves: {task}\n\n"
                 f"![{task}: evaluation SR and episode length over env steps and minutes]({overview.relative_to(out)})"
                 f"\n\n![{task}: each seed]({seeds.relative_to(out)})\n")  # fmt: skip
    figures = epoch_figures(out, rows) if videos else []
    if figures:
        text += "\n## Rollouts at the snapshot epochs (the nominal trial, unperturbed; GIF beside each PNG)\n\n"
        text += "\n".join(f"{label}:\n\n![{label}]({png.relative_to(out)})\n" for label, png in figures)
    return atomic_write(out / "results.md", text.encode())
