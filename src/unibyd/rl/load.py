"""A trained run read back: its tasks, its resolved settings and its policy at a checkpoint — what
`unibyd eval`, `unibyd export`, `unibyd score` and the runtime loop all start from."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from unibyd.errors import UniBYDError

if TYPE_CHECKING:
    from unibyd.mdp.task import Task
    from unibyd.rl.cli import Train
    from unibyd.rl.networks import ActorCritic
    from unibyd.rl.runner import TrainConfig

Which = Literal["best", "last"]


class RunError(UniBYDError, ValueError):
    """A folder is not a run that `unibyd train` wrote, or lacks the checkpoint asked for."""


@dataclasses.dataclass
class LoadedRun:
    """A run's inputs (`Train`), resolved config, tasks (rebuilt, the retargeting cache read back) and
    policy (in eval mode) at checkpoint `path`, trained `epoch` epochs."""

    run_dir: Path
    inputs: Train
    cfg: TrainConfig
    tasks: list[Task]
    model: ActorCritic
    path: Path
    epoch: int


def load_run(run_dir: Path, checkpoint: Which = "best", path: Path | None = None) -> LoadedRun:
    """Read the run in `run_dir` at its `best` checkpoint (`best.pt`, `rl.select_best`; the last
    one where none was kept), its `last`, or the checkpoint file `path` (a snapshot). Raises
    `RunError` naming what is missing."""
    import torch

    from unibyd.config_io import from_dict
    from unibyd.mdp.env import TaskVecEnv
    from unibyd.rl.cli import Train
    from unibyd.rl.networks import load_model
    from unibyd.rl.runner import BEST, CHECKPOINT, TrainConfig, build_model

    config = run_dir / "config.json"
    if not config.exists():
        raise RunError(f"{run_dir} is not a run folder (no config.json)")
    if path is None:
        path = run_dir / BEST if checkpoint == "best" and (run_dir / BEST).exists() else run_dir / CHECKPOINT
    if not path.exists():
        raise RunError(f"{run_dir} holds no checkpoint yet ({path.name} missing)")
    info = json.loads(config.read_text())
    inputs = from_dict(Train, info["inputs"])
    cfg = from_dict(TrainConfig, info["resolved"])
    inputs.quiet = True
    tasks = inputs.run_tasks()
    probe = TaskVecEnv(tasks[:1], 1, cfg.env, nthread=1)
    model = build_model(probe.layout, probe.action_size, cfg, load_base=False)  # the state dict has it all
    probe.close()
    state = torch.load(path, weights_only=False)
    load_model(model, state["model"], path)
    model.eval()
    return LoadedRun(run_dir, inputs, cfg, tasks, model, path, int(state["epoch"]))
