"""Plots of demonstrations (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from unibyd.fileio import atomic_write
from unibyd.human.demo import HumanDemo
from unibyd.human.segment import ContactAnalysis
from unibyd.human.skeleton import FINGERS

FINGER_COLOURS = ("tab:red", "tab:orange", "tab:green", "tab:blue", "tab:purple")


def plot_contacts(demo: HumanDemo, analysis: ContactAnalysis, path: Path | str, title: str = "") -> Path:
    """A PNG of the contact analysis over time: object height and speed, each fingertip's signed
    distance to the surface per hand, contact and hold bands, the manipulation window (green) and
    the physically impossible segments (red)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.arange(demo.num_frames) / demo.fps
    fig, axes = plt.subplots(1 + len(demo.hands), 1, figsize=(10, 2.6 * (1 + len(demo.hands))), sharex=True)
    ax = axes[0]
    ax.plot(t, analysis.height * 100, color="k", label="object height above table [cm]")
    ax.plot(t, analysis.moving.astype(float) * 2, color="0.6", lw=0.8, label="moving (0/2)")
    ax.set_ylabel("cm")
    ax.legend(loc="upper right", fontsize=8)
    for side, ax in zip(demo.sides, axes[1:], strict=True):
        dist = np.clip(analysis.distance[side] * 100, -3, 15)
        for k, finger in enumerate(FINGERS):
            ax.plot(t, dist[:, k], color=FINGER_COLOURS[k], lw=0.9, label=finger)
            on = analysis.contact[side][:, k]
            ax.fill_between(t, -3 - 0.5 * k, -3.4 - 0.5 * k, where=on, color=FINGER_COLOURS[k], step="mid")
        ax.fill_between(t, -6, -6.5, where=analysis.held[side], color="k", step="mid", label="held")
        ax.axhline(0, color="0.5", lw=0.5)
        ax.set_ylabel(f"{side} tip distance [cm]")
        ax.legend(loc="upper right", fontsize=7, ncol=6)
    for ax in axes:
        if analysis.window is not None:
            a, b = analysis.window
            ax.axvspan(a / demo.fps, b / demo.fps, color="tab:green", alpha=0.12)
        for a, b in analysis.impossible:
            ax.axvspan(a / demo.fps, b / demo.fps, color="tab:red", alpha=0.2)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(title or (demo.path.name if demo.path else demo.source))
    return save_figure(fig, path)


def save_figure(fig, path: Path | str, dpi: int = 90) -> Path:
    """Write a matplotlib figure as a PNG atomically and close it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return atomic_write(Path(path), buf.getvalue())
