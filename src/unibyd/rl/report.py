"""A run's report: `report.md` with the evaluation table, the training summary, the training curves
(`curves.png`, `viz.training_plots`) and a rollout video when one was made."""

from __future__ import annotations

import json
import os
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
    """The evaluation summary (`unibyd eval`'s JSON) as a markdown table."""
    return (
        "| trials | SR | SR (2 cm) | PE [cm] | OE [deg] |\n|---|---|---|---|---|\n"
        f"| {int(summary['trials'])} | {summary['SR']:.1%} | {summary['SR_2cm']:.1%} | "
        f"{summary['PE_cm']:.2f} | {summary['OE_deg']:.1f} |\n"
    )


def write_report(run_dir: Path, summary: dict[str, Any], video: Path | None = None) -> Path:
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
    if logs:
        lines.append("![training curves](curves.png)\n")
    if video is not None:
        rel = os.path.relpath(Path(video).resolve(), run_dir.resolve())
        lines.append(f"Rollout of trial 0 (expert left, policy in physics right): ![rollout]({rel})\n")
    return atomic_write(run_dir / "report.md", "\n".join(lines).encode())
