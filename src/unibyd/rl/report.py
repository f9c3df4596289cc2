"""A run's report: `report.md` with the evaluation table, the training summary, the training curves
(`curves.png`, `viz.training_plots`) and a rollout video when one was made."""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from unibyd.fileio import atomic_write


def read_metrics(run_dir: Path) -> list[dict[str, Any]]:
    """The epochs logged in `run_dir/metrics.jsonl` (torn lines skipped)."""
    path = run_dir / "metrics.jsonl"
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except ValueError:
            continue
    return out


def eval_table(summary: dict[str, Any]) -> str:
    """The evaluation summary (`unibyd eval`'s JSON) as a markdown table: one row per task (its
    `tasks` list), and their mean when there are several."""
    rows = summary.get("tasks") or [summary]
    if len(rows) > 1:
        rows = [*rows, {**summary, "task": "mean"}]
    lines = [
        "| task | trials | SR | SR (2 cm) | PE [cm] | OE [deg] | lasted (of the window) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lasted = f"{r['lasted']:.0%}" if "lasted" in r else "—"  # summaries written before it was measured
        lines.append(
            f"| {r.get('task', '')} | {int(r.get('trials', summary['trials']))} | {r['SR']:.1%} | {r['SR_2cm']:.1%} | "
            f"{r['PE_cm']:.2f} | {r['OE_deg']:.1f} | {lasted} |"
        )
    return "\n".join(lines) + "\n"


def from_frames_lines(rows: Sequence[dict[str, Any]], run_dir: Path | None = None) -> str:
    """Markdown lines of the tasks' `unibyd eval --from-frames` results (empty where none ran); plot
    links relative to `run_dir` when given."""
    lines = []
    for r in rows:
        ff = r.get("from_frames")
        if not ff:
            continue
        plot = Path(ff["plot"])
        rel = os.path.relpath(plot.resolve(), run_dir.resolve()) if run_dir is not None else plot.name
        lines.append(
            f"\nStarted every {ff['policy']['every']} frames of {r.get('task', '')} (in the expert's state "
            f"there, unperturbed): the policy {ff['policy_summary']}; the expert's own actions "
            f"{ff['expert_summary']}.\n"
            f"![steps lasted by start frame]({rel})\n"
        )
    return "".join(lines)


def write_report(run_dir: Path, summary: dict[str, Any], videos: Sequence[Path] = ()) -> Path:
    """Write `run_dir/report.md` and `run_dir/curves.png`; returns the report's path."""
    from unibyd.viz.training_plots import plot_training

    logs = read_metrics(run_dir)
    lines = [f"# {summary['task']}\n"]
    if logs:
        last = logs[-1]
        evals = [x for x in logs if "eval/SR" in x]
        lines.append(
            f"Trained {int(last['epoch'])} epochs, {int(last['samples']):,} env steps, "
            f"{last.get('time/elapsed', float('nan')) / 60:.1f} min (training and periodic evaluation); "
            f"training SR over the last 100 episodes at the end {last['sr_window']:.0%} "
            f"(beta {last['schedule/beta']:.2f})."
        )
        if evals:
            best = max(evals, key=lambda x: x["eval/SR"])
            lines.append(
                f"Periodic evaluation ({len(evals)} times): best SR {best['eval/SR']:.0%} at epoch "
                f"{int(best['epoch'])}, last {evals[-1]['eval/SR']:.0%} at epoch {int(evals[-1]['epoch'])}."
            )
        plot_training(logs, run_dir / "curves.png", summary["task"])
    lines.append(
        f"\n## Evaluation (epoch {summary['epoch']}: the policy alone, deterministic, from frame 0, "
        f"perturbed trials)\n\n{eval_table(summary)}"
    )
    lines.append(from_frames_lines(summary.get("tasks") or [], run_dir))
    if logs:
        lines.append("![training curves](curves.png)\n")
    for video in videos:
        rel = os.path.relpath(Path(video).resolve(), run_dir.resolve())
        lines.append(f"Rollout of the nominal trial (unperturbed; expert left, policy right): ![rollout]({rel})\n")
    return atomic_write(run_dir / "report.md", "\n".join(lines).encode())
