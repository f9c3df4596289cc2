"""Training curves of a run (`metrics.jsonl`, one dict per epoch): success rate and episode length
over env steps and over wall-clock time, as the paper's appendix figure shows them."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from unibyd.viz.plots import save_figure


def _series(logs: list[dict[str, Any]], key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(samples, seconds, values) of the epochs that logged `key`."""
    rows = [(x["samples"], x.get("time/elapsed", np.nan), x[key]) for x in logs if key in x]
    if not rows:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    a = np.array(rows, dtype=float)
    return a[:, 0], a[:, 1], a[:, 2]


def plot_training(logs: list[dict[str, Any]], path: Path | str, title: str = "") -> Path:
    """A PNG of 2 x 2 panels: SR over env steps and over wall-clock minutes (training SR over the
    recent episodes, the periodic evaluation SR, the shadow engine's share beta), and the episode length
    over env steps and minutes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharey="row")
    for col, use_time in enumerate((False, True)):
        x_of = (lambda s, t: t / 60.0) if use_time else (lambda s, t: s)
        ax = axes[0, col]
        for key, label, style in (
            ("sr_window", "training SR (last 100 episodes)", dict(color="tab:blue")),
            ("eval/SR", "evaluation SR (policy alone, frame 0)", dict(color="tab:red", marker="o", ms=3)),
            ("eval/lasted", "evaluation: share of the window lasted", dict(color="tab:red", ls=":", lw=1)),
            ("schedule/beta", "shadow engine share beta", dict(color="0.5", ls="--", lw=1)),
        ):
            s, t, v = _series(logs, key)
            ax.plot(x_of(s, t), v, label=label, **style)
        ax.set_ylim(-0.03, 1.03)
        ax.set_ylabel("success rate")
        ax = axes[1, col]
        s, t, v = _series(logs, "episode/length")
        ax.plot(x_of(s, t), v, color="tab:green", label="training episode length [steps]")
        ax.set_ylabel("steps")
        ax.set_xlabel("wall-clock [min]" if use_time else "env steps")
    axes[0, 0].legend(loc="lower left", fontsize=8)
    axes[1, 0].legend(loc="upper left", fontsize=8)
    fig.suptitle(title)
    return save_figure(fig, path)
