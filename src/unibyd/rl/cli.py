"""`unibyd train`: retarget a demonstration (or read the cache), build its task, train a policy.

`--method` takes every benchmark method that trains in one stage (`unibyd bench methods`): `unibyd`
(default: the paper's method with this project's extensions, `docs/deviations.md`), `unibyd-paper`
(the paper's method exactly), Table 2's `base` / `se` / `gr` / `gr_lsc`, `only_rl`, `dexmachina`,
the ablations; `--without bc kl_lr` switches extensions back to the paper's. Every setting is an
option (`--train.ppo.lr`, `--train.env.shadow.stored-action policy`, ...). The resolved config is
written to `RUN/config.json`; `--resume` continues from `RUN/checkpoint.pt`. Started by `torchrun`
with several processes (`torchrun --nproc-per-node 2 -m unibyd.cli -- train ...`; the `--` keeps
torchrun from taking `--run` for its `--run-path`), the run is data-parallel (`rl.distributed`):
each process its own `--train.num-envs` envs per task, one writer.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import tyro

from unibyd.config_io import to_json_dict
from unibyd.retarget.cli import _Inputs
from unibyd.rl.evaluate import EvalConfig
from unibyd.rl.report import eval_table, from_frames_lines, write_report
from unibyd.rl.runner import CHECKPOINT, TrainConfig
from unibyd.rl.select_best import SELECTION
from unibyd.sim.backend import SimName
from unibyd.sim.grip import GripConfig
from unibyd.sim.physics import PhysicsConfig

if TYPE_CHECKING:
    from unibyd.mdp.env import TaskVecEnv
    from unibyd.mdp.task import Task


def method_config(cfg: TrainConfig, method: str, off: tuple[str, ...] = ()) -> TrainConfig:
    """`cfg` as benchmark method `method` (`bench.methods.METHODS`: `unibyd`, `unibyd-paper`, `base`,
    `se`, ...) makes it, with the extensions `off` (`rl.extensions`) set back to the paper's values."""
    from unibyd.bench.methods import METHODS
    from unibyd.errors import UniBYDError
    from unibyd.rl.extensions import EXTENSIONS, without

    m = METHODS.get(method)
    if m is None or m.config is None:
        trainable = [k for k, v in METHODS.items() if v.config is not None]
        why = "trains nothing (it replays the expert: `unibyd replay`)" if m is not None else "is unknown"
        raise UniBYDError(f"method {method!r} {why}; `unibyd train --method` takes: {', '.join(trainable)}")
    unknown = [n for n in off if n not in EXTENSIONS]
    if unknown:
        raise UniBYDError(f"unknown extensions {unknown} in --without; known: {', '.join(EXTENSIONS)}")
    return without(m.config(cfg), *off)


INPUTS = "inputs"
"""A run folder's copies of its demonstrations (`Train.relocatable`)."""

IMITATOR = "imitator"
"""The folder, inside a two-stage method's run (ManipTrans-style), of its hand-only imitator."""


def budget_share(cfg: TrainConfig, share: float) -> TrainConfig:
    """`cfg` with `share` of its epochs (at least one) and of its minutes."""
    minutes = None if cfg.max_minutes is None else cfg.max_minutes * share
    return dataclasses.replace(cfg, max_epochs=max(1, round(cfg.max_epochs * share)), max_minutes=minutes)


@dataclasses.dataclass
class Train(_Inputs):
    """Train a policy on a demonstration retargeted to a hand.

    The options most runs need: `--demo FILE --hand HAND` (a built-in name, a URDF / MJCF path or
    `menagerie:NAME`), `--objects DIR` (object meshes), `--run DIR`, `--method METHOD` (`unibyd bench
    methods`), `--max-epochs N`, `--max-minutes M`, `--sim cpu|warp` (as `unibyd bench` and `eval` spell
    them; also `--train.max-epochs` ...), `--train.num-envs N`, `--train.seed S`, `--resume`. The rest
    tune the method (docs/train.md)."""

    run_dir: Annotated[Path, tyro.conf.arg(name="run")] = Path("runs/train")
    """Run folder: config.json, metrics.jsonl, checkpoint.pt."""
    method: str = "unibyd"
    """A benchmark method (`unibyd bench methods`): `unibyd` (the paper's method with this project's
    extensions, docs/deviations.md), `unibyd-paper` (the paper's method exactly), `base`, `se`, `gr`,
    `gr_lsc`, `only_rl`, `dexmachina`, an ablation, ..."""
    without: tuple[str, ...] = ()
    """Extensions to switch back to the paper's form (`rl.extensions`: bc, kl_lr, ...)."""
    resume: bool = False
    """Continue from RUN/checkpoint.pt (same curriculum) instead of starting over."""
    train: TrainConfig = dataclasses.field(default_factory=TrainConfig)
    physics: PhysicsConfig = dataclasses.field(default_factory=PhysicsConfig)
    grip: GripConfig = dataclasses.field(default_factory=GripConfig)
    quiet: bool = False
    """No progress bar."""
    hand_only: bool = False
    """Train on the task without its object (the table stays): the hand follows the expert alone, no
    object terms, failures or observations (ManipTrans's first stage, the imitator that
    `--train.base-policy` learns a residual on)."""
    also: tuple[str, ...] = ()
    """More tasks for the same policy, one per entry: `HAND` (this demonstration retargeted to another
    hand) or `DEMO.npz:HAND`. One policy is trained across all of them (the paper's cross-embodiment
    training: the unified spaces fit every hand); `--train.num-envs` envs each."""

    def task_inputs(self) -> list[Train]:
        """This run's inputs, one per task: itself, then one per `also` entry."""
        out: list[Train] = [self]
        for spec in self.also:
            demo, sep, hand = spec.partition(".npz:")
            if sep:
                out.append(dataclasses.replace(self, demo=Path(demo + ".npz"), hand=hand, hand_left=None, also=()))
            else:
                out.append(dataclasses.replace(self, hand=spec, hand_left=None, also=()))
        return out

    def run_tasks(self) -> list[Task]:
        """The tasks of this run (`Task`s), with distinct names."""
        tasks = [t.run_task() for t in self.task_inputs()]
        seen: dict[str, int] = {}
        for t in tasks:
            seen[t.name] = seen.get(t.name, 0) + 1
            if seen[t.name] > 1:
                t.name = f"{t.name}#{seen[t.name]}"
        return tasks

    def run_task(self) -> Task:
        from unibyd.mdp.task import Task
        from unibyd.sim.table import table_of

        demo, hands, cfg, expert, _, _ = self._run(progress=not self.quiet)
        prepared = self._prepared(demo, hands, cfg)
        shape = prepared.shape(self.objects)
        name = f"{Path(self.demo).stem}/{'+'.join(h.name for h in hands.values())}"
        table = table_of(prepared, shape)
        if self.hand_only:
            return Task.build(f"{name}/hand_only", hands, expert, None, table, self.physics, self.grip)
        return Task.build(name, hands, expert, shape, table, self.physics, self.grip)

    def relocatable(self) -> Train:
        """These inputs as a run folder records them: every path absolute, and each demonstration
        copied into `RUN/inputs/` (`load.relocate` falls back to the copy where the original has
        moved or the folder went to another machine)."""
        from unibyd.fileio import atomic_write

        def copied(demo: Path) -> Path:
            copy = self.run_dir / INPUTS / demo.name
            if demo.exists() and demo.resolve() != copy.resolve():
                copy.parent.mkdir(parents=True, exist_ok=True)
                atomic_write(copy, demo.read_bytes())
            return demo.resolve()

        def absolute(source: str) -> str:
            return str(Path(source).resolve()) if Path(source).suffix in (".urdf", ".xml") else source

        also = []
        for spec in self.also:
            demo, sep, hand = spec.partition(".npz:")
            also.append(f"{copied(Path(demo + '.npz'))}:{absolute(hand)}" if sep else absolute(spec))
        return dataclasses.replace(
            self, demo=copied(Path(self.demo)), hand=absolute(self.hand), also=tuple(also),
            hand_left=None if self.hand_left is None else absolute(self.hand_left),
            objects=tuple(Path(o).resolve() for o in self.objects), run_dir=self.run_dir.resolve(),
            cache_dir=None if self.cache_dir is None else self.cache_dir.resolve(),
        )  # fmt: skip

    def _imitator_first(self, cfg: TrainConfig) -> TrainConfig:
        """A two-stage method (ManipTrans-style): its hand-only imitator (`base`, the hand without the
        object) trained first in `RUN/imitator` on a third of the budget (read back once done), then
        `cfg` on the other two thirds as a residual policy on the imitator's."""
        import contextlib
        import io

        from unibyd.fileio import atomic_write
        from unibyd.rl.runner import BEST

        imitator = self.run_dir / IMITATOR
        if not (imitator / "done").exists():
            first = dataclasses.replace(self, run_dir=imitator, hand_only=True, method="base", without=(),
                                        train=budget_share(self.train, 1 / 3),
                                        resume=(imitator / CHECKPOINT).exists())  # fmt: skip
            if not self.quiet:
                print(f"stage 1 of 2: the hand-only imitator -> {imitator}")
            with contextlib.redirect_stdout(io.StringIO()) if self.quiet else contextlib.nullcontext():
                first.run()
            atomic_write(imitator / "done", b"")
        rest = budget_share(self.train, 2 / 3)
        base = imitator / BEST if (imitator / BEST).exists() else imitator / CHECKPOINT
        return dataclasses.replace(cfg, base_policy=base, max_epochs=rest.max_epochs, max_minutes=rest.max_minutes)

    def run(self) -> None:
        from unibyd.bench.methods import METHODS
        from unibyd.fileio import atomic_write
        from unibyd.rl.distributed import from_environment
        from unibyd.rl.runner import Trainer

        cfg = method_config(self.train, self.method, self.without)
        if METHODS[self.method].imitator:
            cfg = self._imitator_first(cfg)
        comm = from_environment()  # data-parallel when started by torchrun with several processes
        tasks = self.run_tasks()
        trainer = Trainer(tasks, cfg, self.run_dir, comm=comm)
        if self.resume:
            trainer.load()
            if comm.is_writer:
                print(f"resumed {self.run_dir / CHECKPOINT} at epoch {trainer.epoch}")
        elif comm.is_writer and (self.run_dir / CHECKPOINT).exists():
            raise SystemExit(f"error: {self.run_dir} already holds a run; --resume it or choose another --run")
        if comm.is_writer:
            info = {"task": " + ".join(t.name for t in tasks), "inputs": to_json_dict(self.relocatable()),
                    "resolved": to_json_dict(cfg), "processes": comm.world}  # fmt: skip
            atomic_write(self.run_dir / "config.json", json.dumps(info, indent=1).encode())
        try:
            logs = trainer.run(progress=not self.quiet and comm.is_writer)
        finally:
            comm.close()
        if logs and comm.is_writer:
            last = logs[-1]
            print(
                f"epoch {trainer.epoch}: SR (last {trainer.curriculum.cfg.window} training episodes) "
                f"{last['sr_window']:.0%}, reward/step {last['reward/total']:.2f}, {last['fps']:.0f} steps/s "
                f"-> {self.run_dir}"
            )
            chosen = self.run_dir / SELECTION
            if chosen.exists():
                sel = json.loads(chosen.read_text())
                scores = ", ".join(f"epoch {r['epoch']} {r['SR']:.0%}" for r in sel["candidates"])
                print(f"best.pt: epoch {sel['chosen']} of {scores} (SR over {sel['trials']} trials each)")


@dataclasses.dataclass
class Eval:
    """Evaluate a trained policy: the policy alone from frame 0, perturbed trials, SR / PE / OE."""

    run_dir: Annotated[Path, tyro.conf.arg(name="run")]
    """The run folder written by `unibyd train`."""
    checkpoint: Literal["last", "best"] = "last"
    """`last` (default: the policy training ended with, the paper's and the figure to report; results
    in `eval.json`, `eval.md`, `report.md`) or `best` (`best.pt`: the highest of the top periodic
    checkpoints re-evaluated on validation trials when training ended, `rl.select_best`; else the
    highest periodic SR; when none was kept, the last; results in `eval_best.json`, `eval_best.md`).
    Validation and periodic trials share no perturbation with the test trials (`--stream test`)."""
    eval: Annotated[EvalConfig, tyro.conf.OmitArgPrefixes] = dataclasses.field(default_factory=EvalConfig)
    """Trials and their perturbations (`--trials`, `--object-shift`, ...)."""
    json: bool = False
    """Print the result as JSON."""
    video: Path | None = None
    """Also render the nominal trial (unperturbed, from frame 0; the expert beside the policy in physics)
    as a GIF or MP4."""
    from_frames: int = 0
    """Also start the policy, and the expert's own actions, at every this-many-th frame (in the
    expert's state there, unperturbed): where along the demonstration each loses the object
    (`rl.evaluate.from_frames`; `RUN/from_frames.png`, and in eval.json). 0: off."""
    sim: SimName | None = None
    """The simulation backend of the trials, the video and `--from-frames`: `cpu` or `warp` (default:
    the one the run trained on, `--train.sim`). A policy trained on one and evaluated on the other is a
    sim-to-sim check."""
    replace: bool = False
    """Write `eval.json` / `report.md` even where they hold an evaluation over more trials. Without it a
    smaller evaluation (a quick `--trials 4`) goes to `eval_trials<N>.json` / `.md` beside them."""

    def _stem(self) -> str:
        """Where this evaluation's results go: `eval` (`eval_best` for best.pt), or `eval_trials<N>`
        where the run already holds one over more trials and `--replace` was not given."""
        stem = "eval" if self.checkpoint == "last" else "eval_best"
        prior = self.run_dir / f"{stem}.json"
        if self.replace or not prior.exists():
            return stem
        before = int(json.loads(prior.read_text()).get("trials", 0))
        return stem if self.eval.trials >= before else f"{stem}_trials{self.eval.trials}"

    def _envs(self, task: Task, cfg: TrainConfig, n: int, nthread: int | None) -> TaskVecEnv:
        """`n` envs of `task` on this evaluation's backend."""
        from unibyd.mdp.env import TaskVecEnv

        return TaskVecEnv([task], n, cfg.env, sim=self.sim or cfg.sim, nthread=nthread)

    def run(self) -> None:
        from unibyd.fileio import atomic_write
        from unibyd.rl.evaluate import evaluate, mean_over_tasks
        from unibyd.rl.load import load_run

        if self.checkpoint == "best" and self.eval.stream != "test":
            raise SystemExit(f"error: best.pt was chosen on validation / periodic trials; evaluate it on the "
                             f"test stream (--stream test), not --stream {self.eval.stream}")  # fmt: skip
        run = load_run(self.run_dir, self.checkpoint)
        model, tasks, cfg = run.model, run.tasks, run.cfg
        rows, videos = [], []
        for k, task in enumerate(tasks):
            result = evaluate(model, lambda n, t=task: self._envs(t, cfg, n, cfg.nthread), self.eval)
            row = {"task": task.name, **result.as_dict()}
            if self.video is not None:
                from unibyd.rl.evaluate import rollout_qpos
                from unibyd.viz.replay_video import save_replay_media

                out = self.video if len(tasks) == 1 else self.video.with_stem(f"{self.video.stem}_{k}")
                qpos, ok = rollout_qpos(model, self._envs(task, cfg, 1, 1))
                sc = task.scene
                videos.append(save_replay_media(sc, qpos, task.expert, sc.hands, task.shape, task.table, out))
                row |= {"video": str(videos[-1]), "video_success": ok}
            if self.from_frames > 0:
                row |= self._from_frames(model, task, cfg, k if len(tasks) > 1 else None)
            rows.append(row)
        mean = mean_over_tasks(rows)
        summary = {"run": str(self.run_dir), "task": " + ".join(t.name for t in tasks), "epoch": run.epoch,
                   "checkpoint": self.checkpoint, **mean, "trials": self.eval.trials, "sim": self.sim or cfg.sim,
                   "eval_config": dataclasses.asdict(self.eval), "tasks": rows}  # fmt: skip
        which = "the last checkpoint" if self.checkpoint == "last" else "best.pt (chosen on validation trials)"
        md = (f"# Evaluation of {summary['task']} (epoch {run.epoch}, {which})\n\n{eval_table(summary)}"
              f"{from_frames_lines(rows)}")  # fmt: skip
        stem = self._stem()
        atomic_write(self.run_dir / f"{stem}.md", md.encode())
        atomic_write(self.run_dir / f"{stem}.json", json.dumps(summary, indent=1).encode())
        if stem == "eval":
            write_report(self.run_dir, summary, videos)
        if self.json:
            print(json.dumps(summary, indent=1))
        else:
            print(md)
        if stem.endswith(f"_trials{self.eval.trials}"):
            kept = stem.removesuffix(f"_trials{self.eval.trials}")
            print(f"note: {self.run_dir / kept}.json holds an evaluation over more trials and is kept (so is "
                  f"report.md); this one is in {self.run_dir / stem}.json (--replace: overwrite)",
                  file=sys.stderr)  # fmt: skip

    def _from_frames(self, model, task, cfg, k: int | None) -> dict[str, Any]:
        """The policy's and the expert's `from_frames` on `task`, plotted into the run folder."""
        from unibyd.rl.evaluate import from_frames
        from unibyd.viz.from_frames_plot import plot_from_frames

        factory = lambda n: self._envs(task, cfg, n, cfg.nthread)
        policy, expert = from_frames(model, factory, self.from_frames), from_frames(None, factory, self.from_frames)
        plot = self.run_dir / ("from_frames.png" if k is None else f"from_frames_{k}.png")
        plot_from_frames(policy, expert, plot, task.name)
        return {"from_frames": {"policy": policy.as_dict(), "expert": expert.as_dict(), "plot": str(plot),
                                "policy_summary": policy.summary(), "expert_summary": expert.summary()}}  # fmt: skip
