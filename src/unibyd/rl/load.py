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
    recorded = dict(info["inputs"])
    if "no_cache" in recorded:  # runs trained before 2026-12-22 record `no_cache`, now `cache`
        recorded["cache"] = not recorded.pop("no_cache")
    inputs = relocate(from_dict(Train, recorded), run_dir)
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


def relocate(inputs: Train, run_dir: Path) -> Train:
    """A run's recorded inputs, read where the folder now is: a demonstration that is not where it
    was recorded is read from the run's copy (`RUN/inputs/<name>`), and the run folder is `run_dir`.
    Raises `RunError` naming both places when neither holds it."""
    from unibyd.rl.cli import INPUTS

    def found(demo: Path) -> Path:
        if demo.exists():
            return demo
        copy = run_dir / INPUTS / demo.name
        if copy.exists():
            return copy
        raise RunError(f"{run_dir}: its demonstration {demo} does not exist, and the run holds no copy "
                       f"({copy}; runs trained before 2026-12-22 kept none): put the file back there")  # fmt: skip

    also = []
    for spec in inputs.also:
        demo, sep, hand = spec.partition(".npz:")
        also.append(f"{found(Path(demo + '.npz'))}:{hand}" if sep else spec)
    return dataclasses.replace(inputs, demo=found(Path(inputs.demo)), also=tuple(also), run_dir=run_dir)
