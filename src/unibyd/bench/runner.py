"""Run one benchmark entry (task x method x seed) into one JSON, and a sweep of them.

An entry trains with `unibyd train`'s trainer under a budget (`Budget`), evaluates the policy training
ended with (its SR) and, labelled `selected` beside it, `best.pt` (chosen on validation trials) with
`unibyd eval`'s protocol, and writes `OUT/runs/<task>/<method>/seed<k>.json`
atomically. A sweep skips entries whose JSON exists and resumes an entry whose run folder holds a
checkpoint (a killed sweep continues where it stopped). With `extend`, a finished entry that stopped
at its budget's epochs or minutes trains on from its last checkpoint when the budget has grown
(`extends`), and its JSON records what it had before. Entries run here (`--workers N` processes) or
as Ray tasks on a cluster (`--executor ray`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import os
import socket
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from unibyd.bench.methods import METHODS
from unibyd.bench.metrics import SR_GOAL, first_at_goal
from unibyd.bench.per_hand import hand_results
from unibyd.bench.suite import TaskSpec
from unibyd.errors import BenchError
from unibyd.fileio import atomic_write
from unibyd.rl.runner import TrainConfig

if TYPE_CHECKING:
    from unibyd.rl.cli import Train


@dataclasses.dataclass(frozen=True)
class Budget:
    """What one entry may spend."""

    max_epochs: int = 500
    max_minutes: float | None = 30.0
    num_envs: int = 64
    eval_every: int = 25
    """Epochs between periodic evaluations (they pick the best checkpoint and time-to-SR)."""
    trials: int = 1000
    """Final evaluation trials (the paper's 1,000), of the last checkpoint (the entry's SR) and of
    `best.pt` beside it (`selected`)."""
    select_trials: int = 64
    """Trials for each candidate when the best checkpoint is chosen (`TrainConfig.select_trials`)."""
    t_decay: float | None = None
    """Shadow-engine fade-out [epochs] (None: the paper's 150); short budgets need shorter."""
    torch_threads: int | None = 1
    nthread: int | None = 1
    snapshots: tuple[int, ...] = (100, 200, 400)
    """Epochs whose policies are kept for the epoch figure (`unibyd bench report --videos`; the
    paper's figure: 100, 200, 400)."""

    @classmethod
    def smoke(cls) -> Budget:
        """`make demo`'s epochs, `T_decay` / `T_early` and trials (synthetic gripper lift: 97 % evaluation
        SR in 100 epochs, ~3 min), but the entropy decays over `T_decay` (60) here, over its default 150
        in `make demo` (`train_config`)."""
        return cls(max_epochs=100, max_minutes=None, num_envs=64, eval_every=10, trials=1000, t_decay=60.0,
                   snapshots=(25, 50, 100))  # fmt: skip


@dataclasses.dataclass(frozen=True)
class Paths:
    """Where inputs live: the GRAB data folder, the shared hands folder, object mesh folders."""

    data: Path | None = None
    hands: Path | None = None
    objects: tuple[Path, ...] = ()


PROTOCOL = 2
"""The entry's evaluation protocol: 2 (issue 41) is the last checkpoint on 1,000 trials of
`rl.evaluate.EvalConfig`'s perturbations (the start, weight, observation noise, control delay), the
paper's methods exactly (`bench.methods`); entries without it (protocol 1) reported `best.pt` on 100
trials perturbed by <= 5 mm / 5 deg, with our extensions in every method."""


def entry_path(out: Path, task: TaskSpec, method: str, seed: int) -> Path:
    return out / "runs" / task.name.replace("/", "__") / method / f"seed{seed}.json"


def finished_entries(out: Path, entries: Iterable[tuple[TaskSpec, str, int]]) -> dict[tuple[TaskSpec, str, int], Path]:
    """The JSON of each of `entries` (task, method, seed) that a sweep has already written under `out`."""
    paths = {e: entry_path(out, *e) for e in entries}
    return {e: p for e, p in paths.items() if p.exists()}


def settled_entries(out: Path, jobs: Iterable[tuple[TaskSpec, str, int, Budget]],
                    extend: bool = False) -> dict[tuple[TaskSpec, str, int], Path]:  # fmt: skip
    """The JSON of each of `jobs` (task, method, seed, budget) that a sweep will not run: every
    finished one, but with `extend` not those that `extends` to their budget."""
    jobs = list(jobs)
    done = finished_entries(out, (j[:3] for j in jobs))
    old = [p for p in done.values() if json.loads(p.read_text()).get("protocol", 1) != PROTOCOL]
    if old:
        raise BenchError(f"{len(old)} finished entries under {out} were measured under evaluation protocol 1 (e.g. "
                         f"{old[0]}): the methods' names and the evaluation have changed since (protocol "
                         f"{PROTOCOL}); sweep into a new --out folder")  # fmt: skip
    if not extend:
        return done
    budgets = {j[:3]: j[3] for j in jobs}
    return {e: p for e, p in done.items() if not extends(json.loads(p.read_text()), budgets[e])}


def outgrown_entries(out: Path, jobs: Iterable[tuple[TaskSpec, str, int, Budget]]) -> list[Path]:
    """The JSONs of `jobs` that `--extend` would train on: finished under a smaller budget than the
    job's (none where a budget differs in more than `EXTENSIBLE`; `extends` names that)."""
    jobs = list(jobs)
    done = finished_entries(out, (j[:3] for j in jobs))
    try:
        kept = settled_entries(out, jobs, extend=True)
    except BenchError:
        return []
    return [p for e, p in done.items() if e not in kept]


EXTENSIBLE = ("max_epochs", "max_minutes")
"""The budget fields an extension may raise; every other must equal the entry's."""


def _training_stage(method: str, budget: Budget) -> Budget:
    """The budget of the run whose checkpoint an entry resumes (ManipTrans-style: its residual stage)."""
    if not METHODS[method].imitator:
        return budget
    from unibyd.rl.cli import budget_share

    rest = budget_share(budget_config(0, budget), 2 / 3)
    return dataclasses.replace(budget, max_epochs=rest.max_epochs, max_minutes=rest.max_minutes)


def extends(row: dict[str, Any], budget: Budget) -> bool:
    """Whether the finished entry `row` trains on under `budget`: it trains, it stopped at its recorded
    budget's epochs or minutes (not by the early stop), and `budget` leaves it more of both.
    Raises `BenchError` when `budget` differs from the recorded one in more than `EXTENSIBLE`.
    ManipTrans-style's imitator keeps the epochs it had; its residual stage gets two thirds of `budget`."""
    if METHODS[row["method"]].config is None:
        return False  # the Retarget replay trains nothing
    old = row["budget"]
    new = json.loads(json.dumps(dataclasses.asdict(budget)))
    differ = [k for k in new if k not in EXTENSIBLE and new[k] != old.get(k)]
    if differ:
        changes = ", ".join(f"{k} {old.get(k)} -> {new[k]}" for k in differ)
        raise BenchError(f"{row['task']} {row['method']} seed {row['seed']}: --extend raises only "
                         f"{' / '.join(EXTENSIBLE)}, but {changes}")  # fmt: skip
    was = _training_stage(row["method"], dataclasses.replace(budget, **{k: old[k] for k in EXTENSIBLE}))
    now = _training_stage(row["method"], budget)
    minutes = row["train_minutes"] - row.get("imitator_minutes", 0.0)  # the stage's own, evaluations included
    capped = row["epochs"] >= was.max_epochs or (was.max_minutes is not None and minutes >= was.max_minutes)
    room = now.max_epochs > row["epochs"] and (now.max_minutes is None or now.max_minutes > minutes)
    return capped and room


def _demo_file(out: Path, task: TaskSpec, paths: Paths) -> Path:
    kind, name = task.demo.split(":", 1)
    if kind == "synth":
        path = out / "demos" / f"{name}.npz"
        if not path.exists():
            from unibyd.human.synth import synthesize

            synthesize(name, seed=0).save(path)
        return path
    if paths.data is None:
        raise BenchError(f"task {task.name} needs GRAB data: pass --data DIR (with {name}.npz)")
    path = paths.data / f"{name}.npz"
    if not path.exists():
        raise BenchError(f"task {task.name}: no {path}")
    return path


def _hand_source(task: TaskSpec, paths: Paths, hand: str | None = None) -> str:
    hand = task.hand if hand is None else hand
    if "/" not in hand:
        return hand  # a built-in hand
    if paths.hands is None:
        raise BenchError(f"task {task.name} needs the robot hands folder: pass --hands-dir DIR")
    return str(paths.hands / hand)


def task_train(task: TaskSpec, out: Path, paths: Paths, run_dir: Path) -> Train:
    """The `unibyd train` inputs of a benchmark task (its demo, its hands: several train one policy
    across them, the object folders; 30 fps), quiet, its run in `run_dir` (`Train.run_tasks` alone
    writes nothing there)."""
    from unibyd.rl.cli import Train

    first, *more = (_hand_source(task, paths, h) for h in task.hands)
    return Train(demo=_demo_file(out, task, paths), hand=first, also=tuple(more), objects=paths.objects,
                 fps=30.0, run_dir=run_dir, quiet=True)  # fmt: skip


def train_config(method: str, seed: int, budget: Budget) -> TrainConfig:
    """The method's training configuration under `budget`."""
    make = METHODS[method].config
    assert make is not None
    return make(budget_config(seed, budget))


def budget_config(seed: int, budget: Budget) -> TrainConfig:
    """The training configuration of `budget` (its epochs, minutes, envs, schedules, ...) before a
    method makes it its own (`train_config`; `unibyd train --method`)."""
    cfg = TrainConfig()
    cur = cfg.curriculum
    if budget.t_decay is not None:
        cur = dataclasses.replace(cur, t_decay=budget.t_decay, t_early=budget.t_decay * 2 / 3,
                                  t_entropy_decay=budget.t_decay)  # fmt: skip
    cfg = dataclasses.replace(
        cfg, curriculum=cur, seed=seed, max_epochs=budget.max_epochs, max_minutes=budget.max_minutes,
        num_envs=budget.num_envs, eval_every=budget.eval_every, torch_threads=budget.torch_threads,
        nthread=budget.nthread, snapshot_epochs=budget.snapshots, select_trials=budget.select_trials,
    )  # fmt: skip
    return cfg


def task_budget(budget: Budget, task: TaskSpec, max_minutes: float | None = None,
                max_epochs: int | None = None) -> Budget:  # fmt: skip
    """`budget` with the task's own minutes and epochs (`TaskSpec.max_minutes` / `max_epochs`, where
    its tier sets them), and those with `max_minutes` / `max_epochs` when given (the command line's)."""
    minutes = next((m for m in (max_minutes, task.max_minutes) if m is not None), budget.max_minutes)
    epochs = next((e for e in (max_epochs, task.max_epochs) if e is not None), budget.max_epochs)
    return dataclasses.replace(budget, max_minutes=minutes, max_epochs=epochs)


def time_to_goal(metrics: list[dict[str, Any]], goal: float = SR_GOAL) -> dict[str, float | None]:
    """Env steps and minutes at the first periodic evaluation with SR >= goal (None: never)."""
    m = first_at_goal(metrics, goal)
    if m is None:
        return {"steps_to_sr": None, "minutes_to_sr": None}
    return {"steps_to_sr": float(m["samples"]), "minutes_to_sr": m["time/elapsed"] / 60.0}


def run_entry(task: TaskSpec, method: str, seed: int, out: Path, budget: Budget, paths: Paths,
              extend: bool = False) -> dict[str, Any]:  # fmt: skip
    """Train and evaluate one entry (or load its JSON when it exists, unless `extend` and it `extends`
    to `budget`: then it trains on from its checkpoint); returns the JSON's content."""
    from unibyd.rl.cli import Eval
    from unibyd.rl.evaluate import SUMMARY_KEYS, EvalConfig
    from unibyd.rl.report import read_metrics
    from unibyd.rl.runner import BEST, CHECKPOINT

    path = entry_path(out, task, method, seed)
    before: dict[str, Any] | None = None
    if path.exists():
        written: dict[str, Any] = json.loads(path.read_text())
        if not (extend and extends(written, budget)):
            return written
        before = written
    run_dir = path.with_suffix("")
    if before is not None and not (run_dir / CHECKPOINT).exists():
        raise BenchError(f"cannot extend {path}: its run folder has no {CHECKPOINT} to train on from")
    t0 = time.perf_counter()
    train = task_train(task, out, paths, run_dir)
    row: dict[str, Any] = {"protocol": PROTOCOL, "task": task.name, "category": task.category, "group": task.group,
                           "hand": task.hand, "demo": task.demo, "method": method,
                           "mechanism": METHODS[method].mechanism, "seed": seed,
                           "budget": dataclasses.asdict(budget)}  # fmt: skip
    evaluation = EvalConfig(trials=budget.trials, seed=seed)
    row["eval_config"] = dataclasses.asdict(evaluation)
    if METHODS[method].config is None:
        from unibyd.mdp.env import TaskVecEnv
        from unibyd.rl.evaluate import evaluate

        tasks = train.run_tasks()
        results = [evaluate(None, lambda n, t=t: TaskVecEnv([t], n, nthread=budget.nthread), evaluation).as_dict()
                   for t in tasks]  # fmt: skip
        mean = {k: sum(r[k] for r in results) / len(results) for k in results[0]}
        row |= mean | {"epochs": 0, "env_steps": 0.0, "train_minutes": 0.0, "steps_to_sr": None,
                                   "minutes_to_sr": None}  # fmt: skip
        summary = {"tasks": [{"task": t.name, **r} for t, r in zip(tasks, results, strict=True)]}  # as eval.json
    else:
        # the method's own config is made by `Train` (`--method`), which also trains a two-stage
        # method's imitator first (ManipTrans-style: a third of the budget, hand only)
        train = dataclasses.replace(train, train=budget_config(seed, budget), method=method,
                                    resume=(run_dir / CHECKPOINT).exists())  # fmt: skip
        with contextlib.redirect_stdout(io.StringIO()):
            train.run()
            Eval(run_dir=run_dir, eval=evaluation).run()  # the policy training ended with: the entry's SR
            if (run_dir / BEST).exists():  # beside it, labelled: the checkpoint chosen on validation trials
                Eval(run_dir=run_dir, eval=evaluation, checkpoint="best").run()
        summary = json.loads((run_dir / "eval.json").read_text())
        if (run_dir / "eval_best.json").exists():
            from unibyd.rl.select_best import SELECTION

            chosen = json.loads((run_dir / "eval_best.json").read_text())
            on = "validation" if (run_dir / SELECTION).exists() else "periodic"  # too few candidates to re-evaluate
            row["selected"] = {"epoch": chosen["epoch"], "chosen_on": on, **{k: chosen[k] for k in SUMMARY_KEYS}}
        metrics = read_metrics(run_dir)
        row |= {k: summary[k] for k in (*SUMMARY_KEYS, "trials")}
        last = metrics[-1] if metrics else {"epoch": 0, "samples": 0.0, "time/elapsed": 0.0}
        keys = ("epoch", "samples", "time/elapsed", "eval/SR", "eval/lasted", "episode/length")
        row |= {
            "epochs": last["epoch"], "evaluated_epoch": summary["epoch"], "env_steps": float(last["samples"]),
            "train_minutes": last["time/elapsed"] / 60.0, **time_to_goal(metrics),
            "curve": [{k: m[k] for k in keys if k in m} for m in metrics if "eval/SR" in m],
        }  # fmt: skip
        if METHODS[method].imitator:  # the imitator's steps and minutes count too
            first_log = read_metrics(run_dir / "imitator") or [{"samples": 0.0, "time/elapsed": 0.0}]
            steps, minutes = float(first_log[-1]["samples"]), first_log[-1]["time/elapsed"] / 60.0
            row |= {"imitator_env_steps": steps, "imitator_minutes": minutes, "env_steps": row["env_steps"] + steps,
                    "train_minutes": row["train_minutes"] + minutes}  # fmt: skip
            if row["steps_to_sr"] is not None:
                row["steps_to_sr"] += steps
                row["minutes_to_sr"] += minutes
    if (hands := hand_results(summary)) is not None:  # one policy across several hands: each apart
        row["per_hand"] = hands
    row["seconds"] = time.perf_counter() - t0
    if before is not None:  # what the entry had before each extension, oldest first
        kept = ("budget", "epochs", "evaluated_epoch", "env_steps", "train_minutes", *SUMMARY_KEYS)
        row["extended_from"] = [*before.get("extended_from", []), {k: before[k] for k in kept if k in before}]
        row["seconds"] += before["seconds"]
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"  # where it ran (a Ray node, a pool process)
    payload = json.dumps(row, indent=1)
    atomic_write(path, payload.encode())
    return json.loads(payload)  # what a resumed sweep reads back (tuples become lists)


Executor = Literal["local", "ray"]


def run_sweep(
    tasks: Sequence[TaskSpec], methods: Sequence[str], seeds: int | Sequence[int], out: Path,
    budget: Budget | Callable[[TaskSpec], Budget], paths: Paths,
    workers: int = 1, progress: Callable[[dict[str, Any]], None] | None = None, executor: Executor = "local",
    ray_address: str | None = None, extend: bool = False,
) -> list[dict[str, Any]]:  # fmt: skip
    """Every (task, method, seed) entry, in completion order; started seed by seed (a sweep cut short
    has every task and method of its first seeds rather than all seeds of its first tasks). `seeds`:
    how many (0 .. seeds - 1), or which.
    `executor` `local`: here, `workers` > 1 in that many processes; `ray`: one Ray task per entry on
    the cluster at `ray_address` (None: `$RAY_ADDRESS`, else a local Ray instance), each asking for
    the CPUs its budget uses. `budget`: every entry's, or a task's budget by task (`task_budget`).
    Entries whose JSON exists are read back first and not reported to `progress`, which hears of
    each entry this call runs (so a resumed sweep's rate and ETA count only those); with `extend`,
    those that `extends` to their budget train on instead."""
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise BenchError(f"unknown methods {unknown}; valid: {', '.join(METHODS)}")
    budget_of = budget if callable(budget) else (lambda _: budget)
    seed_list = range(seeds) if isinstance(seeds, int) else seeds
    jobs = [(t, m, s, budget_of(t)) for s in seed_list for t in tasks for m in methods]
    done = settled_entries(out, jobs, extend)
    rows: list[dict[str, Any]] = [json.loads(path.read_text()) for path in done.values()]
    jobs = [j for j in jobs if j[:3] not in done]

    def finished(row: dict[str, Any]) -> None:
        rows.append(row)
        if progress is not None:
            progress(row)

    if executor == "ray":
        for row in _run_on_ray(jobs, out, paths, ray_address, extend):
            finished(row)
        return rows
    if workers <= 1:
        for t, m, s, b in jobs:
            finished(run_entry(t, m, s, out, b, paths, extend))
        return rows
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(run_entry, t, m, s, out, b, paths, extend) for t, m, s, b in jobs]
        for f in as_completed(futures):
            finished(f.result())
    return rows


def _run_job(job: tuple[TaskSpec, str, int, Budget], out: Path, paths: Paths, extend: bool) -> dict[str, Any]:
    """`run_entry` of one (task, method, seed, budget) job (a Ray task's signature)."""
    task, method, seed, budget = job
    return run_entry(task, method, seed, out, budget, paths, extend)


def _run_on_ray(
    jobs: list[tuple[TaskSpec, str, int, Budget]], out: Path, paths: Paths, address: str | None, extend: bool
) -> Iterator[dict[str, Any]]:
    """Each entry as a Ray task; yields rows as they finish. The output and data folders must be on a
    file system every node sees (the tasks write their JSONs and run folders into `out`)."""
    try:
        import ray
    except ImportError:
        raise BenchError("--executor ray needs Ray: pip install 'unibyd[ray]'") from None
    if not jobs:
        return
    started = not ray.is_initialized()
    if started:
        ray.init(address=address, ignore_reinit_error=True, include_dashboard=False, log_to_driver=False)
    try:
        remote = ray.remote(max_retries=1)(_run_job)
        pending = [
            remote.options(num_cpus=max(j[3].nthread or 1, j[3].torch_threads or 1)).remote(
                j, out.resolve(), paths, extend
            )
            for j in jobs
        ]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    finally:
        if started:
            ray.shutdown()
