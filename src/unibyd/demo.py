"""`make demo` / `unibyd demo`: the pipeline on built-in defaults.

At this stage of the project the pipeline is the hand layer, the demonstrations and retargeting:
every built-in hand, left and right, is built, its morphology derived, held still under gravity for
1 s as a physics check, and rendered with its fingertips marked; then a one-hand and a two-hand
synthetic demonstration are made, validated, analysed and rendered (a GIF, a picture strip and the
contact plot); then each is retargeted to a 2-, 3- and 5-finger built-in hand (the two-hand one to a
pair), with the human and the robot rendered side by side and the errors printed; then each expert
is replayed in physics, without support (the paper's Retarget baseline) and with the shadow engine's
full object support, scored with SR / PE / OE, and the supported replay rendered beside the expert;
finally each becomes a task of the training MDP, whose episodes are run from start frames across the
trajectory at the start of training (beta = 1: the shadow engine executes the expert's actions and
supports the object) and by an untrained policy alone (zero actions, beta = 0).

Finally a policy is trained end to end (`TRAIN_TASK` retargeted to `TRAIN_HAND`, `unibyd train`, ~6
minutes on a 2-core CPU), evaluated on 100 perturbed trials from frame 0 (`unibyd eval`) and
reported in `runs/demo/report.md` with the training curves and a rollout GIF. To fit those minutes
the shadow engine fades over 60 epochs and the goal reward may start at 40 (the paper: 150 and 100
of its much larger epochs); everything else is the default.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import mujoco
import numpy as np
from tqdm import tqdm

from unibyd.fileio import atomic_write
from unibyd.hands import builtin
from unibyd.hands.load import load_hand
from unibyd.viz.render import render_views, save_contact_sheet, save_hand_picture

T = TypeVar("T")

DEMO_TASKS = ("pour", "handover_r2l")
"""The synthetic demonstrations made by the demo: one hand and two hands."""


TRAIN_TASK, TRAIN_HAND = "lift", "parallel_gripper"
"""The synthetic demonstration and built-in hand the demo trains a policy on."""


def run_demo(out: Path, run: Path = Path("runs/demo"), train: bool = True) -> dict[str, dict[str, object]]:
    """Build, check and render every built-in hand into `out`, then make, check and render the
    synthetic demonstrations `DEMO_TASKS` into `out/human`, retarget, replay and run them as tasks;
    then (`train`) train and evaluate a policy in the run folder `run` (started over each time).
    Returns the hands' summary it writes."""
    seconds: dict[str, float] = {}

    def timed(stage: str, fn: Callable[[], T]) -> T:
        start = time.perf_counter()
        result = fn()
        seconds[stage] = time.perf_counter() - start
        return result

    summary = timed("hands", lambda: _hands(out))
    timed("demonstrations", lambda: _demonstrations(out / "human"))
    timed("retargeting", lambda: _retargeting(out / "human", out / "retarget"))
    timed("replays", lambda: _replays(out / "human", out / "retarget", out / "replay"))
    timed("task episodes", lambda: _task_episodes(out / "human", out / "retarget"))
    if train:
        timed("training + evaluation", lambda: _training(out / "human", run))
    print(f"\n{stage_times(seconds)}")
    return summary


def stage_times(seconds: dict[str, float]) -> str:
    """One line: the demo's minutes in all and each stage's seconds (stage -> seconds)."""
    parts = ", ".join(f"{stage} {s:.0f} s" for stage, s in seconds.items())
    return f"demo done in {sum(seconds.values()) / 60:.1f} min ({parts}; {os.cpu_count()} cores)"


def _training(demos: Path, run: Path) -> None:
    import shutil

    from unibyd.human.synth import synthesize
    from unibyd.mdp.curriculum import CurriculumConfig
    from unibyd.rl.cli import Eval, Train
    from unibyd.rl.evaluate import EvalConfig
    from unibyd.rl.runner import TrainConfig

    demo = demos / f"{TRAIN_TASK}.npz"
    synthesize(TRAIN_TASK, seed=0).save(demo)
    shutil.rmtree(run, ignore_errors=True)
    cfg = TrainConfig(curriculum=CurriculumConfig(t_decay=60.0, t_early=40.0), max_epochs=100, eval_every=10)
    print(f"\ntraining a policy on the synthetic {TRAIN_TASK} with the {TRAIN_HAND} -> {run}/")
    Train(demo=demo, hand=TRAIN_HAND, fps=30.0, run_dir=run, train=cfg).run()
    Eval(run_dir=run, eval=EvalConfig(trials=100), video=run / "rollout.gif").run()
    print(f"report (evaluation, training curves, rollout): {run / 'report.md'}")


RETARGET_HANDS = ("parallel_gripper", "three_finger", "five_finger_dexterous")
"""The built-in hands the demo retargets its demonstrations to."""


def _retargeting(demos: Path, out: Path) -> None:
    from unibyd.human.demo import load_demo
    from unibyd.human.prepare import prepare_demo
    from unibyd.retarget.pipeline import RetargetConfig, retarget_demo
    from unibyd.viz.expert_video import save_expert_media

    cfg = RetargetConfig(fps=30.0)
    rows = []
    jobs = [(task, name) for task in DEMO_TASKS for name in RETARGET_HANDS]
    for task, name in tqdm(jobs, desc="retargeting", unit="run"):
        demo = load_demo(demos / f"{task}.npz")
        hands = {side: load_hand(name if side == "right" else f"{name}_left") for side in demo.sides}
        expert, report = retarget_demo(demo, hands, cfg)
        expert.save(out / f"{task}_{name}.npz")
        side = demo.sides[0] if len(demo.sides) == 1 else None
        prepared = prepare_demo(demo, fps=cfg.fps, side=side, crop=cfg.crop)
        save_expert_media(
            expert, prepared, hands, prepared.shape(), out / f"{task}_{name}.gif", fps=12, size=(320, 240)
        )
        for h in report.hands:
            rows.append(
                (
                    task,
                    h.hand,
                    h.fingertip_err_mm,
                    h.fingertip_err_p95_mm,
                    max(h.max_penetration_mm, h.max_table_penetration_mm),
                    report.frames / max(report.seconds, 1e-9),
                )
            )
    print(
        f"\n{'demo':14s} {'robot hand':30s} {'tip err mean/p95 [mm]':>22s} {'penetration [mm]':>17s} {'frames/s':>9s}"
    )
    for task, hand, err, p95, pen, fps in rows:
        print(f"{task:14s} {hand:30s} {err:10.1f} / {p95:5.1f}      {pen:11.1f} {fps:10.0f}")
    print(f"\nexpert trajectories and side-by-side GIFs (human left, robot right): {out}/")


def _expert_job(demos: Path, experts: Path, task: str, name: str):
    """The expert `task` x hand `name` written by `_retargeting`, its hands, object shape and table."""
    from unibyd.human.demo import load_demo
    from unibyd.human.prepare import prepare_demo
    from unibyd.retarget.expert import load_expert
    from unibyd.sim.table import table_of

    demo = load_demo(demos / f"{task}.npz")
    expert = load_expert(experts / f"{task}_{name}.npz")
    hands = {side: load_hand(name if side == "right" else f"{name}_left") for side in demo.sides}
    prepared = prepare_demo(demo, fps=expert.fps, side=demo.sides[0] if len(demo.sides) == 1 else None)
    shape = prepared.shape()
    return expert, hands, shape, table_of(prepared, shape)


def _replays(demos: Path, experts: Path, out: Path) -> None:
    from unibyd.sim.physics import PhysicsConfig
    from unibyd.sim.replay import replay
    from unibyd.sim.scene import build_scene
    from unibyd.viz.replay_video import save_replay_media

    rows = []
    jobs = [(task, name) for task in DEMO_TASKS for name in RETARGET_HANDS]
    for task, name in tqdm(jobs, desc="physics replays", unit="run"):
        expert, hands, shape, table = _expert_job(demos, experts, task, name)
        scene = build_scene(hands, shape, table, expert.obj_pos[0], physics=PhysicsConfig().at_rate(expert.fps))
        baseline = replay(scene, expert, 0.0, shape=shape)
        supported = replay(scene, expert, 1.0, shape=shape)
        save_replay_media(
            scene, supported.qpos, expert, hands, shape, table, out / f"{task}_{name}.gif", fps=12, size=(320, 240)
        )
        rows.append((task, name, baseline, supported))
    print(
        f"\n{'demo':14s} {'robot hand':24s} {'Retarget baseline: SR  PE[cm] OE[deg]':>38s}"
        f" {'full support: SR  PE  OE':>28s}"
    )
    for task, name, b, f in rows:
        mb, mf = b.metrics, f.metrics
        print(
            f"{task:14s} {name:24s} {mb.sr:>22.0%} {mb.pe_cm:6.2f} {mb.oe_deg:6.1f}"
            f" {mf.sr:>14.0%} {mf.pe_cm:5.2f} {mf.oe_deg:5.1f}"
        )
    print(f"\nphysics replays with full support beside the expert (expert left, physics right): {out}/")


def _demonstrations(out: Path) -> None:
    from unibyd.human.inspect import format_summary, summarize
    from unibyd.human.synth import synthesize
    from unibyd.viz.demo_video import save_demo_media
    from unibyd.viz.plots import plot_contacts

    for task in tqdm(DEMO_TASKS, desc="synthetic demonstrations", unit="demo"):
        demo = synthesize(task, seed=0)
        demo.save(out / f"{task}.npz")
        info, analysis = summarize(demo)
        assert analysis is not None  # primitives need no files
        shape = demo.shape()
        plot_contacts(demo, analysis, out / f"{task}_contacts.png", title=f"synthetic {task} (seed 0)")
        save_demo_media(demo, shape, out / f"{task}.png", contacts=analysis.contact)
        save_demo_media(demo, shape, out / f"{task}.gif", fps=12, size=(320, 240), contacts=analysis.contact)
        tqdm.write(format_summary(info))
    print(
        f"\ndemonstrations: {out}/ (.npz, .gif, .png strip, _contacts.png); try `unibyd human inspect {out}/pour.npz`"
    )


def _hands(out: Path) -> dict[str, dict[str, object]]:
    out.mkdir(parents=True, exist_ok=True)
    names = [n for n in builtin.names() if n not in builtin.BUILDERS]
    summary: dict[str, dict[str, object]] = {}
    fronts = []
    for name in tqdm(names, desc="built-in hands", unit="hand"):
        hand = load_hand(name)
        data = hand.make_data()
        start = data.xpos[1].copy()
        for _ in range(round(1.0 / hand.model.opt.timestep)):
            mujoco.mj_step(hand.model, data)
        info = hand.describe()
        info["hold_drift_mm"] = round(float(np.linalg.norm(data.xpos[1] - start)) * 1e3, 4)
        views = render_views(hand)  # rendered once: the hand's own picture and the contact sheet
        info["png"] = str(save_hand_picture(hand, out / f"{name}.png", views=views))
        summary[name] = info
        fronts.append((hand, views["front"]))
    sheet = save_contact_sheet(fronts, out / "hands.png")
    atomic_write(out / "hands.json", json.dumps(summary, indent=2).encode())
    print(f"\n{'hand':36s} descriptor      mass[kg]  1s-hold drift[mm]")
    for name, info in summary.items():
        print(f"{name:36s} {info['descriptor']!s:15s} {info['mass_kg']:8.3f}  {info['hold_drift_mm']:.4f}")
    print(f"\nall hands: {sheet}; one picture per hand and hands.json in {out}/")
    return summary


def _task_episodes(demos: Path, experts: Path) -> None:
    import dataclasses

    import torch

    from unibyd.mdp.curriculum import Curriculum
    from unibyd.mdp.env import TaskVecEnv, first_episodes
    from unibyd.mdp.task import Task

    rows = []
    jobs = [(task, name) for task in DEMO_TASKS for name in RETARGET_HANDS]
    for task, name in tqdm(jobs, desc="task MDP episodes", unit="task"):
        expert, hands, shape, table = _expert_job(demos, experts, task, name)
        t = Task.build(f"{task}/{name}", hands, expert, shape, table)
        starts = torch.arange(0, t.num_frames - 20, 6)
        env = TaskVecEnv([t], len(starts))
        result = [t.name, len(starts)]
        for beta in (1.0, 0.0):
            env.schedule = dataclasses.replace(Curriculum().schedule(), beta=beta)
            env.reset_at(starts)
            result.append(int(first_episodes(env)[0].sum()))
        env.close()
        rows.append(result)
    print(f"\n{'task':36s} {'starts':>6s} {'beta = 1 (shadow engine)':>25s} {'policy alone, zero actions':>27s}")
    for name, n, full, alone in rows:
        print(f"{name:36s} {n:6d} {full:>15d} succeed {alone:>17d} succeed")
