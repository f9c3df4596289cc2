"""Rollouts of one run at chosen epochs, like the paper's epoch 100 / 200 / 400 figure: the policy
of each snapshot (`TrainConfig.snapshot_epochs`) alone in physics from frame 0 (the nominal evaluation trial),
as a grid PNG (a row per epoch, four moments of its episode each) and a GIF of the episodes side by
side."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import numpy.typing as npt
import torch
from PIL import Image, ImageDraw

from unibyd.fileio import atomic_write
from unibyd.rl.runner import SNAPSHOTS


def snapshot_paths(run_dir: Path) -> list[tuple[int, Path]]:
    """(epoch, checkpoint) of every snapshot of a run, by epoch."""
    found = []
    for p in (run_dir / SNAPSHOTS).glob("epoch*.pt"):
        m = re.fullmatch(r"epoch(\d+)\.pt", p.name)
        if m:
            found.append((int(m.group(1)), p))
    return sorted(found)


def _label(image: npt.NDArray[np.uint8], text: str) -> npt.NDArray[np.uint8]:
    img = Image.fromarray(image)
    draw = ImageDraw.Draw(img)
    draw.rectangle((0, 0, 8 + 7 * len(text), 18), fill=(0, 0, 0))
    draw.text((4, 3), text, fill=(255, 255, 255))
    return np.asarray(img)


def epoch_figure(run_dir: Path, out_stem: Path, size: tuple[int, int] = (320, 240)) -> list[Path]:
    """Write `out_stem.png` (grid) and `out_stem.gif` for the run's snapshots (its first task);
    returns the paths (none without snapshots)."""
    from unibyd.mdp.env import TaskVecEnv
    from unibyd.rl.evaluate import rollout_qpos
    from unibyd.rl.load import load_run
    from unibyd.rl.networks import load_model
    from unibyd.score.frames import moments
    from unibyd.viz.demo_video import write_media
    from unibyd.viz.render import save_png
    from unibyd.viz.rollout_frames import render_rollout_frames

    snaps = snapshot_paths(run_dir)
    if not snaps:
        return []
    run = load_run(run_dir, path=snaps[0][1])
    task = run.tasks[0]
    rows, episodes, labels = [], [], []
    for epoch, path in snaps:
        load_model(run.model, torch.load(path, weights_only=False)["model"], path)
        env = TaskVecEnv([task], 1, run.cfg.env, nthread=1)
        qpos, ok = rollout_qpos(run.model, env)
        if len(qpos) == 0:  # ended on its first step: show the start
            lay = env.groups[0].backend.state_layout
            qpos = task.targets.states[0][lay.qpos].numpy()[None]
        env.close()
        label = f"epoch {epoch}: " + ("success" if ok else f"failed after {len(qpos) + 1} steps")
        frames = render_rollout_frames(task, qpos, moments(len(qpos)), size)
        rows.append(np.concatenate([_label(frames[0], label), *frames[1:]], axis=1))
        episodes.append(qpos)
        labels.append(label)
    outputs = [save_png(Image.fromarray(np.concatenate(rows, axis=0)), out_stem.with_suffix(".png"))]
    longest = max(len(q) for q in episodes)
    stride = max(1, int(np.ceil(longest / 120)))
    steps = np.arange(0, longest, stride)
    clips = [render_rollout_frames(task, q, np.minimum(steps, len(q) - 1), size) for q in episodes]
    video = [np.concatenate([_label(c[k], lab) for c, lab in zip(clips, labels, strict=True)], axis=1)
             for k in range(len(steps))]  # fmt: skip
    outputs.append(write_media(video, out_stem.with_suffix(".gif"), task.expert.fps / stride))
    atomic_write(out_stem.with_suffix(".txt"), "\n".join(labels).encode())
    return outputs
