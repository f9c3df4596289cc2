"""`unibyd bench` (run a tier of the suite) and `unibyd bench report DIR` (its tables and curves)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Annotated, Literal

import tyro

from unibyd.bench.suite import DEV_METHODS, SMOKE_METHODS, TaskSpec, Tier


@dataclasses.dataclass
class Bench:
    """Run a benchmark tier: every (task, method, seed) trained, evaluated, one JSON each; resumable.
    Also: `unibyd bench report DIR` (tables, CSVs, plots of a sweep's folder) and `unibyd bench
    methods [METHOD ...] [--json]` (what each method switches on) and `unibyd bench experts` (whether
    each task's expert passes its own tests at β = 1)."""

    tier: Tier = "smoke"
    """`smoke` (synthetic, minutes), `dev` (GRAB lifts per hand group, hours), `full` (cluster / GPU)."""
    out: Path = Path("runs/bench")
    """Output folder (runs/<task>/<method>/seed<k>.json and their run folders)."""
    methods: tuple[str, ...] = ()
    """Methods (default: the tier's; see `unibyd.bench.methods.METHODS`)."""
    hands: tuple[str, ...] = ()
    """Only tasks whose hand contains one of these strings (e.g. panda inspire)."""
    groups: tuple[str, ...] = ()
    """Only these hand groups (e.g. 2-finger)."""
    seeds: int | None = None
    """Seeds per entry (default: 1 for smoke, 3 otherwise)."""
    first_seed: int = 0
    """The first seed: the sweep runs seeds `first_seed .. first_seed + seeds - 1` (e.g. `--seeds 2
    --first-seed 3` adds seeds 3 and 4 to a folder that has 0-2)."""
    workers: int = 1
    """Entries run side by side in separate processes."""
    executor: Literal["local", "ray"] = "local"
    """Where entries run: `local` (`--workers` processes on this machine) or `ray` (one Ray task per
    entry; the `ray` extra; `--out` and the data folders on a file system every node sees)."""
    ray_address: str | None = None
    """The Ray cluster (default `$RAY_ADDRESS`, else a local Ray instance on this machine)."""
    data: Path | None = None
    """GRAB data folder (`<sequence>.npz`), needed by GRAB tasks."""
    hands_dir: Path | None = None
    """Folder of the robot hands named by path (e.g. ../shared/assets/hands)."""
    objects: tuple[Path, ...] = ()
    """Extra object mesh folders."""
    max_minutes: float | None = None
    """Training budget per entry [min] (default: the tier's, 30 for `dev` and `full` but 60 for the
    `dev` Panda task and 50 for the `dev` Inspire; see `unibyd.bench.suite`)."""
    max_epochs: int | None = None
    """Training epochs per entry at most (default: the tier's, 500 but 750 for the `dev` Panda and 1200
    for the `dev` Inspire)."""
    dry_run: bool = False
    """List the entries the sweep would run (finished ones skipped), what their inputs lack, and an
    estimate of the hours it takes (`bench.plan`); run nothing."""
    extend: bool = False
    """Let finished entries that stopped at their budget's epochs or minutes train on from their last
    checkpoint up to a larger `--max-epochs` / `--max-minutes` (the JSON keeps what each had before,
    in `extended_from`); without it a finished entry is skipped."""

    def run(self) -> None:
        from tqdm import tqdm

        from unibyd.bench.progress import watch
        from unibyd.bench.report import write_report
        from unibyd.bench.runner import Budget, Paths, outgrown_entries, run_sweep, settled_entries, task_budget
        from unibyd.bench.suite import select, tier_tasks

        tasks = select(tier_tasks(self.tier), self.hands, self.groups)
        if not tasks:
            raise SystemExit(f"error: no task of tier {self.tier} matches --hands {self.hands} --groups {self.groups}")
        methods = self.methods or (SMOKE_METHODS if self.tier == "smoke" else DEV_METHODS)
        if self.first_seed < 0:
            raise SystemExit(f"error: --first-seed must be >= 0, not {self.first_seed}")
        seeds = range(self.first_seed, self.first_seed + (self.seeds or (1 if self.tier == "smoke" else 3)))
        tier_budget = Budget.smoke() if self.tier == "smoke" else Budget(max_minutes=30.0)

        def budget(task: TaskSpec) -> Budget:
            return task_budget(tier_budget, task, self.max_minutes, self.max_epochs)

        paths = Paths(self.data, self.hands_dir, self.objects)
        n = len(tasks) * len(methods) * len(seeds)
        jobs = [(t, m, s, budget(t)) for s in seeds for t in tasks for m in methods]
        settled = settled_entries(self.out, jobs, self.extend)
        done_before = len(settled)
        if self.dry_run:
            from unibyd.bench.plan import estimate, missing_inputs, plan_text

            todo = [j for j in jobs if j[:3] not in settled]
            print(plan_text(estimate(todo, self.out, self.tier), done_before, self.workers,
                            missing_inputs(tasks, paths), self.out))  # fmt: skip
            return
        outgrown = [] if self.extend else outgrown_entries(self.out, jobs)
        if outgrown:
            print(f"note: {len(outgrown)} finished entries stopped at a smaller budget than this sweep's and are "
                  f"read back as they are (--extend trains them on), e.g. {outgrown[0]}")  # fmt: skip
        with tqdm(total=n, initial=done_before, desc=f"bench {self.tier}", unit="run") as bar:
            status = {"running": "", "last": ""}  # the entries in flight (their epochs), the last one done

            def show(**now: str) -> None:
                status.update(now)
                bar.set_postfix_str(" | ".join(v for v in status.values() if v))

            def done(row: dict) -> None:
                show(last=f"last: {row['task']} {row['method']} s{row['seed']} SR={row['SR']:.2f}")
                bar.update()

            stop = watch(self.out, lambda text: show(running=text))
            try:
                run_sweep(tasks, methods, seeds, self.out, budget, paths, self.workers, done,
                          executor=self.executor, ray_address=self.ray_address, extend=self.extend)  # fmt: skip
            finally:
                stop()
        print(f"report: {write_report(self.out)}")


@dataclasses.dataclass
class BenchReport:
    """Tables (markdown, CSV) and training curves of a benchmark folder."""

    out: Annotated[Path, tyro.conf.Positional] = Path("runs/bench")
    """The folder `unibyd bench --out` wrote."""
    videos: bool = False
    """Also render each trained entry's rollouts at its snapshot epochs (`OUT/figures/`: a grid PNG and
    a GIF per entry, like the paper's epoch 100 / 200 / 400 figure)."""

    publish: Path | None = None
    """Also copy the report's CSVs and its tables (`tables.md`: `results.md` without the figures) into
    this folder, e.g. `docs/results/<sweep>` (what docs/results.md quotes)."""

    def run(self) -> None:
        from unibyd.bench.report import publish, write_report

        report = write_report(self.out, videos=self.videos)
        if self.publish is not None:
            print(f"published: {publish(report, self.publish)}")
        print(report.read_text())


@dataclasses.dataclass
class BenchMethods:
    """Every benchmark method's effective switches: mechanisms, learning signals, extensions on, and
    each field in which it differs from `unibyd-paper` (the paper's method exactly)."""

    methods: Annotated[tuple[str, ...], tyro.conf.Positional] = ()
    """Methods to show (default: all)."""
    json: bool = False
    """Print JSON (one object a method) instead of text."""

    def run(self) -> None:
        import json

        from unibyd.bench.method_table import method_rows, text_table
        from unibyd.bench.methods import METHODS
        from unibyd.errors import BenchError

        unknown = [m for m in self.methods if m not in METHODS]
        if unknown:
            raise BenchError(f"unknown methods {unknown}; valid: {', '.join(METHODS)}")
        rows = method_rows(list(self.methods) or None)
        print(json.dumps(rows, indent=1) if self.json else text_table(rows))


@dataclasses.dataclass
class BenchExperts:
    """Whether each task's expert passes its own tests (`bench.experts`): the training test at β = 1,
    the goal phase's test with full support (and 3 cm / 30 deg at every step), the unsupported
    replay; a task whose expert fails its training test at β = 1 is not learnable as set up. Writes
    OUT/experts.csv and OUT/experts.md; a JSON per task in OUT/experts/ (a rerun skips the tasks
    done)."""

    tier: Tier = "dev"
    """The tier whose tasks are checked."""
    out: Path = Path("runs/bench")
    """Output folder (the sweep's, or any)."""
    hands: tuple[str, ...] = ()
    """Only tasks whose hand contains one of these strings."""
    groups: tuple[str, ...] = ()
    """Only these hand groups."""
    data: Path | None = None
    """GRAB data folder (`<sequence>.npz`), needed by GRAB tasks."""
    hands_dir: Path | None = None
    """Folder of the robot hands named by path (e.g. ../shared/assets/hands)."""
    objects: tuple[Path, ...] = ()
    """Extra object mesh folders."""
    method: str = "unibyd"
    """The method whose environment and first-epoch schedule the training test uses."""
    stride: int = 6
    """Every `stride`-th frame up to the training's last start frame is a start."""
    max_starts: int = 48
    """At most this many starts per task (a long window's stride widens)."""

    def run(self) -> None:
        import json

        from tqdm import tqdm

        from unibyd.bench.experts import check_table, check_task, summary_line
        from unibyd.bench.report import _csv, markdown
        from unibyd.bench.runner import Budget, Paths, task_train, train_config
        from unibyd.bench.suite import select, tier_tasks
        from unibyd.fileio import atomic_write

        tasks = select(tier_tasks(self.tier), self.hands, self.groups)
        if not tasks:
            raise SystemExit(f"error: no task of tier {self.tier} matches --hands {self.hands} --groups {self.groups}")
        cfg = train_config(self.method, 0, Budget())
        paths = Paths(self.data, self.hands_dir, self.objects)
        rows = []
        for spec in tqdm(tasks, desc="expert checks", unit="task"):
            path = self.out / "experts" / f"{spec.name.replace('/', '__')}.json"
            if path.exists():  # a list: one row per hand of the task
                rows += json.loads(path.read_text())
                continue
            mine = [check_task(t, cfg, self.stride, self.max_starts) | {"group": spec.group}
                    for t in task_train(spec, self.out, paths, path.with_suffix("")).run_tasks()]  # fmt: skip
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write(path, json.dumps(mine, indent=1).encode())
            rows += mine
        header, body = check_table(rows)
        atomic_write(self.out / "experts.csv", _csv(header, body))
        text = f"# Expert checks ({self.tier} tier, method {self.method})\n\n{summary_line(rows)}\n\n"
        atomic_write(self.out / "experts.md", (text + markdown(header, body)).encode())
        print(text + markdown(header, body))
