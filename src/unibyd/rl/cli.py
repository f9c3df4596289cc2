"""`unibyd train`: retarget a demonstration (or read the cache), build its task, train a policy.

`--method unibyd` (default) is the paper's method; `--method base` is its Table 2 base: imitation
reward only, no shadow engine, no goal reward, no entropy bonus, no bound loss. Every setting is an
option (`--train.ppo.lr`, `--train.env.shadow.stored-action policy`, ...). The resolved config is
written to `RUN/config.json`; `--resume` continues from `RUN/checkpoint.pt`.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Annotated, Literal

import tyro

from unibyd.config_io import from_dict, to_json_dict
from unibyd.retarget.cli import _Inputs
from unibyd.rl.evaluate import EvalConfig
from unibyd.rl.report import eval_table, write_report
from unibyd.rl.runner import BEST, CHECKPOINT, TrainConfig
from unibyd.sim.grip import GripConfig
from unibyd.sim.physics import PhysicsConfig

Method = Literal["unibyd", "base"]


def method_config(cfg: TrainConfig, method: Method) -> TrainConfig:
    """`cfg` for `method`: `base` switches off the shadow engine, the goal reward (and its annealing),
    the entropy bonus and the bound loss."""
    if method == "unibyd":
        return cfg
    cur = dataclasses.replace(cfg.curriculum, w_goal_max=0.0, w_goal_min=0.0, w_imi_min=cfg.curriculum.w_imi_max,
                              entropy_start=0.0)  # fmt: skip
    shadow = dataclasses.replace(cfg.env.shadow, enabled=False)
    return dataclasses.replace(
        cfg,
        env=dataclasses.replace(cfg.env, shadow=shadow),
        curriculum=cur,
        ppo=dataclasses.replace(cfg.ppo, c_bound=0.0),
    )


@dataclasses.dataclass
class Train(_Inputs):
    """Train a policy on a demonstration retargeted to a hand."""

    run_dir: Annotated[Path, tyro.conf.arg(name="run")] = Path("runs/train")
    """Run folder: config.json, metrics.jsonl, checkpoint.pt."""
    method: Method = "unibyd"
    """`unibyd` (the paper's method) or `base` (imitation only; the paper's Table 2 base)."""
    resume: bool = False
    """Continue from RUN/checkpoint.pt (same curriculum) instead of starting over."""
    train: TrainConfig = dataclasses.field(default_factory=TrainConfig)
    physics: PhysicsConfig = dataclasses.field(default_factory=PhysicsConfig)
    grip: GripConfig = dataclasses.field(default_factory=GripConfig)
    quiet: bool = False
    """No progress bar."""

    def run_task(self):
        from unibyd.mdp.task import Task
        from unibyd.sim.table import table_of

        demo, hands, cfg, expert, _, _ = self._run(progress=not self.quiet)
        prepared = self._prepared(demo, hands, cfg)
        shape = prepared.shape(self.objects)
        name = f"{Path(self.demo).stem}/{'+'.join(h.name for h in hands.values())}"
        return Task.build(name, hands, expert, shape, table_of(prepared, shape), self.physics, self.grip)

    def run(self) -> None:
        from unibyd.fileio import atomic_write
        from unibyd.rl.runner import Trainer

        cfg = method_config(self.train, self.method)
        task = self.run_task()
        trainer = Trainer([task], cfg, self.run_dir)
        if self.resume:
            trainer.load()
            print(f"resumed {self.run_dir / CHECKPOINT} at epoch {trainer.epoch}")
        elif (self.run_dir / CHECKPOINT).exists():
            raise SystemExit(f"error: {self.run_dir} already holds a run; --resume it or choose another --run")
        info = {"task": task.name, "inputs": to_json_dict(self), "resolved": to_json_dict(cfg)}
        atomic_write(self.run_dir / "config.json", json.dumps(info, indent=1).encode())
        logs = trainer.run(progress=not self.quiet)
        if logs:
            last = logs[-1]
            print(
                f"epoch {trainer.epoch}: SR (last {trainer.curriculum.cfg.window} training episodes) "
                f"{last['sr_window']:.0%}, reward/step {last['reward/total']:.2f}, {last['fps']:.0f} steps/s "
                f"-> {self.run_dir}"
            )


@dataclasses.dataclass
class Eval:
    """Evaluate a trained policy: the policy alone from frame 0, perturbed trials, SR / PE / OE."""

    run_dir: Annotated[Path, tyro.conf.arg(name="run")]
    """The run folder written by `unibyd train`."""
    checkpoint: Literal["best", "last"] = "best"
    """`best` (the highest periodic evaluation SR during training, when one was kept) or `last`."""
    eval: Annotated[EvalConfig, tyro.conf.OmitArgPrefixes] = dataclasses.field(default_factory=EvalConfig)
    """Trials and their perturbations (`--trials`, `--object-shift`, ...)."""
    json: bool = False
    """Print the result as JSON."""
    video: Path | None = None
    """Also render evaluation trial 0 (expert beside the policy in physics) as a GIF or MP4."""

    def run(self) -> None:
        import torch

        from unibyd.fileio import atomic_write
        from unibyd.mdp.env import TaskVecEnv
        from unibyd.rl.evaluate import evaluate
        from unibyd.rl.networks import ActorCritic, load_model

        config = self.run_dir / "config.json"
        if not config.exists():
            raise SystemExit(f"error: {self.run_dir} is not a run folder (no config.json)")
        info = json.loads(config.read_text())
        train = from_dict(Train, info["inputs"])
        cfg = from_dict(TrainConfig, info["resolved"])
        train.quiet = True
        task = train.run_task()
        probe = TaskVecEnv([task], 1, cfg.env, nthread=1)
        model = ActorCritic(probe.obs_size, probe.action_size, probe.layout.norm_mask, cfg.network)
        probe.close()
        path = self.run_dir / BEST if self.checkpoint == "best" and (self.run_dir / BEST).exists() else None
        state = torch.load(path or self.run_dir / CHECKPOINT, weights_only=False)
        load_model(model, state["model"], path or self.run_dir / CHECKPOINT)
        result = evaluate(model, lambda n: TaskVecEnv([task], n, cfg.env, nthread=cfg.nthread), self.eval)
        summary = {"run": str(self.run_dir), "task": task.name, "epoch": state["epoch"], **result.as_dict()}
        md = f"# Evaluation of {task.name} (epoch {state['epoch']})\n\n{eval_table(summary)}"
        atomic_write(self.run_dir / "eval.md", md.encode())
        video = None
        if self.video is not None:
            from unibyd.rl.evaluate import rollout_qpos
            from unibyd.viz.replay_video import save_replay_media

            qpos, ok = rollout_qpos(model, TaskVecEnv([task], 1, cfg.env, nthread=1))
            scene = task.scene
            video = save_replay_media(scene, qpos, task.expert, scene.hands, task.shape, task.table, self.video)
            summary["video"], summary["video_success"] = str(video), ok
        atomic_write(self.run_dir / "eval.json", json.dumps(summary, indent=1).encode())
        write_report(self.run_dir, summary, video)
        if self.json:
            print(json.dumps(summary, indent=1))
        else:
            print(md)
