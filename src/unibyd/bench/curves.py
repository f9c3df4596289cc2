"""The report's training curves, one set of figures per task (the paper's appendix figure):

- `OUT/figures/<task>_curves.png`: periodic evaluation SR (top) and training episode length
  (bottom) over env steps (left) and training minutes (right); per method the mean over its seeds
  (bold, labelled with the seed count) over the span every seed covers, each seed a faint line;
- `OUT/figures/<task>_curves_seeds.png`: a panel per method, SR over env steps, a line per seed
  labelled with its reported SR (100 trials of its kept checkpoint). Where a method's seeds split
  (some cross 80 %, some stay near 0), the mean reads as a middling curve no seed followed; this
  figure shows which seed did what.
"""

from __future__ import annotations

import io
import math
import textwrap
import warnings
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from unibyd.fileio import atomic_write


def curve_series(row: dict[str, Any]) -> dict[str, list[float]]:
    """One entry's periodic checks as series: `steps` (env steps), `minutes` (training wall-clock),
    `SR` [%] (the periodic evaluation's) and `length` (the mean training episode length [steps] at that
    epoch; NaN where the JSON predates it). A two-stage entry (ManipTrans) counts its imitator's steps
    and minutes first, as its `env_steps` and `steps_to_sr` do."""
    steps0, minutes0 = float(row.get("imitator_env_steps", 0.0)), float(row.get("imitator_minutes", 0.0))
    curve = row.get("curve") or []
    return {
        "steps": [steps0 + float(p["samples"]) for p in curve],
        "minutes": [minutes0 + float(p["time/elapsed"]) / 60.0 for p in curve],
        "SR": [100.0 * float(p["eval/SR"]) for p in curve],
        "length": [float(p.get("episode/length", float("nan"))) for p in curve],
    }


def mean_curve(
    series: list[tuple[list[float], list[float]]], points: int = 100
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """The mean over seeds of `(x, y)` curves (x increasing): each interpolated linearly on `points`
    values of x spanning the range every curve covers (empty arrays where the ranges do not meet);
    NaN values of one seed leave it out at that x."""
    series = [(x, y) for x, y in series if len(x)]
    if not series:
        return np.empty(0), np.empty(0)
    lo, hi = max(x[0] for x, _ in series), min(x[-1] for x, _ in series)
    if hi < lo:
        return np.empty(0), np.empty(0)
    grid = np.linspace(lo, hi, points if hi > lo else 1)
    ys = np.stack([np.interp(grid, np.asarray(x, float), np.asarray(y, float)) for x, y in series])
    with warnings.catch_warnings():  # a grid point where every seed is NaN stays NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        return grid, np.nanmean(ys, axis=0)


def _save(fig: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return atomic_write(path, buf.getvalue())


def _title(fig: Any, text: str, fontsize: float = 10.0) -> None:
    """Sets `text` as the figure's title, each of its lines wrapped to the figure's width.

    A task name such as `cubesmall_lift/panda_gripper_glb+inspire_hand_right` has no space to break
    at, so matplotlib's own `wrap=True` would leave it cut at both edges of a narrow figure; the
    budget assumes a mean glyph width of 0.62 em (DejaVu Sans is about 0.55).
    """
    chars = max(16, int(fig.get_figwidth() * 72.0 / (0.62 * fontsize)))
    fig.suptitle("\n".join(textwrap.fill(line, chars) for line in text.split("\n")), fontsize=fontsize)


def _overview(rows: list[dict[str, Any]], methods: list[str], task: str, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex="col", constrained_layout=True)
    for i, m in enumerate(methods):
        mine = [curve_series(r) for r in rows if r["method"] == m]
        c = f"C{i % 10}"
        for row, key in enumerate(("SR", "length")):
            for col, x in enumerate(("steps", "minutes")):
                ax = axes[row, col]
                for s in mine:
                    ax.plot(s[x], s[key], color=c, alpha=0.25, lw=0.8)
                grid, mean = mean_curve([(s[x], s[key]) for s in mine])
                label = f"{m} ({len(mine)} seed{'s' * (len(mine) > 1)})" if (row, col) == (0, 0) else None
                ax.plot(grid, mean, color=c, lw=2.2, label=label)
    axes[0, 0].set(ylabel="evaluation SR [%]", ylim=(-3, 103))
    _title(fig, f"{task}: mean over seeds (faint: each seed)")
    axes[0, 1].set(ylim=(-3, 103))
    axes[1, 0].set(xlabel="env steps", ylabel="training episode length [steps]")
    axes[1, 1].set(xlabel="training minutes")
    axes[0, 0].legend(fontsize=8)
    return _save(fig, path)


def _per_seed(rows: list[dict[str, Any]], methods: list[str], task: str, path: Path) -> Path:
    import matplotlib.pyplot as plt

    cols = min(4, len(methods))
    nrows = math.ceil(len(methods) / cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(3.2 * cols, 2.6 * nrows), sharex=True, sharey=True,
                             squeeze=False, constrained_layout=True)  # fmt: skip
    for ax, m in zip(axes.flat, methods, strict=False):
        for r in sorted((r for r in rows if r["method"] == m), key=lambda r: int(r["seed"])):
            s = curve_series(r)
            ax.plot(s["steps"], s["SR"], color=f"C{int(r['seed']) % 10}", lw=1.2,
                    label=f"seed {r['seed']}: {100 * r['SR']:.0f} %")  # fmt: skip
        ax.axhline(80.0, color="grey", lw=0.6, ls=":")
        ax.set_title(m, fontsize=9)
        ax.legend(fontsize=6, loc="upper left")
        ax.set_ylim(-3, 103)
    for ax in axes.flat[len(methods) :]:
        ax.set_visible(False)
    for ax in axes[:, 0]:
        ax.set_ylabel("evaluation SR [%]")
    for ax in axes[-1, :]:
        ax.set_xlabel("env steps")
    _title(fig, f"{task}\neach seed (legend: SR of its kept checkpoint on 100 trials; dotted: 80 %)")
    return _save(fig, path)


def plot_curves(rows: list[dict[str, Any]], figures: Path, methods: list[str]) -> list[tuple[str, Path, Path]]:
    """Per task with trained entries: (task, overview PNG, per-seed PNG) under `figures`, methods in
    the order of `methods`."""
    by_task: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        if r.get("curve"):
            by_task[r["task"]].append(r)
    if not by_task:
        return []
    import matplotlib

    matplotlib.use("Agg")
    made = []
    for task, mine in by_task.items():
        present = [m for m in methods if any(r["method"] == m for r in mine)]
        stem = figures / task.replace("/", "__")
        made.append((task, _overview(mine, present, task, Path(f"{stem}_curves.png")),
                     _per_seed(mine, present, task, Path(f"{stem}_curves_seeds.png"))))  # fmt: skip
    return made
