"""Where along a demonstration a policy loses the object: steps lasted from every k-th start frame
(`rl.evaluate.from_frames`), the policy beside the expert's own actions, under the line of the steps
left to the window's end (what a success lasts)."""

from __future__ import annotations

from pathlib import Path

from unibyd.rl.evaluate import FromFrames
from unibyd.viz.plots import save_figure


def plot_from_frames(policy: FromFrames, expert: FromFrames | None, path: Path | str, title: str = "") -> Path:
    """A PNG: x the start frame, y the control steps lasted; a filled marker where the episode reached
    the window's end."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 3.8))
    ax.plot(policy.starts, policy.remaining, color="0.6", ls="--", lw=1, label="steps to the window's end")
    for res, label, color in ((policy, "policy", "tab:red"), (expert, "expert's actions (Retarget)", "tab:blue")):
        if res is None:
            continue
        ax.plot(res.starts, res.lengths, color=color, lw=1.2, label=f"{label}: {res.summary()}")
        ax.scatter(res.starts[res.successes], res.lengths[res.successes], color=color, s=12, zorder=3)
    ax.set_xlabel("start frame (the expert's state there, unperturbed)")
    ax.set_ylabel("steps lasted (no support, evaluation test)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    if title:
        ax.set_title(title, fontsize=10)
    return save_figure(fig, path)
