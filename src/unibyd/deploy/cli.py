"""`unibyd export --run DIR --out policy.onnx`, and `unibyd deploy --run DIR` (the runtime loop
driving the simulator as the robot)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import tyro

from unibyd.rl.load import Which

if TYPE_CHECKING:
    import torch

    from unibyd.rl.load import LoadedRun


def expert_observations(run: LoadedRun, per_task: int = 64) -> torch.Tensor:
    """Observations (K, O) at up to `per_task` expert states spread over each task's trajectory."""
    import torch

    from unibyd.mdp.env import TaskVecEnv

    out = []
    for task in run.tasks:
        frames = torch.linspace(0, task.num_frames - 2, min(per_task, task.num_frames - 1)).long()
        env = TaskVecEnv([task], len(frames), run.cfg.env, nthread=1)
        out.append(env.reset_at(frames))
        env.close()
    return torch.cat(out)


@dataclasses.dataclass
class Export:
    """Export a trained policy to ONNX (observation normalisation baked in), checked against torch."""

    run_dir: Annotated[Path, tyro.conf.arg(name="run")]
    """The run folder written by `unibyd train`."""
    out: Path = Path("policy.onnx")
    """The ONNX file to write."""
    checkpoint: Which = "last"
    """`best` (highest periodic evaluation SR) or `last`."""
    json: bool = False
    """Print the summary as JSON."""

    def run(self) -> None:
        from unibyd.deploy.export import export_onnx
        from unibyd.rl.load import load_run

        run = load_run(self.run_dir, self.checkpoint)
        info = export_onnx(run, self.out, expert_observations(run))
        if self.json:
            print(json.dumps(info, indent=1))
        else:
            print(
                f"{info['onnx']}: obs {info['obs_size']} -> action {info['action_size']} at {info['control_hz']:g} Hz "
                f"(epoch {info['epoch']}); ONNX Runtime = torch within {info['max_abs_diff']:.1e} on "
                f"{info['checked_obs']} expert-state observations"
            )


@dataclasses.dataclass
class Deploy:
    """Run the runtime loop with the simulator standing in for the robot: the loop's checks, clamping
    and failure taxonomy over perturbed trials (a real robot: `deploy.robot.Robot`, docs/deploy.md)."""

    run_dir: Annotated[Path, tyro.conf.arg(name="run")]
    """The run folder written by `unibyd train`."""
    onnx: Path | None = None
    """Drive with this exported policy (`unibyd export`) instead of the run's torch checkpoint."""
    checkpoint: Which = "last"
    """The checkpoint (torch policy, and the task's settings either way): `last` (the policy training
    ended with, as `unibyd eval`) or `best`."""
    trials: int = 20
    """Trials; each starts from the evaluation's seeded perturbation of its start (`rl.evaluate`)."""
    seed: int = 0
    """Seed of the perturbations (`unibyd eval`'s)."""
    realtime: bool = False
    """Keep the control rate in wall-clock time, as on a robot."""
    pose_only: bool = False
    """The robot reports positions only (velocities differentiated by the loop), like a pose tracker."""
    json: bool = False
    """Print the summary as JSON."""

    def run(self) -> None:
        from tqdm import tqdm

        from unibyd.deploy.export import OnnxPolicy
        from unibyd.deploy.loop import RuntimeConfig, RuntimeLoop, tally, torch_policy
        from unibyd.deploy.robot import SimRobot
        from unibyd.fileio import atomic_write
        from unibyd.mdp.env import TaskVecEnv
        from unibyd.rl.evaluate import EvalConfig, perturbed_states
        from unibyd.rl.load import load_run

        run = load_run(self.run_dir, self.checkpoint)
        policy = OnnxPolicy(self.onnx) if self.onnx is not None else torch_policy(run.model)
        cfg = RuntimeConfig(realtime=self.realtime, mu_bound=run.cfg.ppo.mu_bound)
        rows = []
        for task in run.tasks:
            probe = TaskVecEnv([task], 1, run.cfg.env, nthread=1)
            starts = perturbed_states(probe, EvalConfig(trials=self.trials, seed=self.seed), 0, self.trials)
            probe.close()
            robot = SimRobot(task, velocities=not self.pose_only)
            loop = RuntimeLoop(task, policy, robot, run.cfg.env.obs, run.cfg.env.action, cfg)
            reports = []
            for k in tqdm(range(self.trials), desc=task.name, disable=self.json, leave=False):
                robot.reset(starts[k])
                reports.append(loop.run())
            robot.close()
            details = [{"outcome": r.outcome, "detail": r.detail, "ticks": r.ticks} for r in reports]
            rows.append({"task": task.name, **tally(reports), "trial_outcomes": [r.outcome for r in reports],
                         "trial_details": details})  # fmt: skip
        summary = {"run": str(self.run_dir), "policy": str(self.onnx or run.path), "epoch": run.epoch,
                   "rate_hz": 1.0 / run.tasks[0].targets.dt, "tasks": rows}  # fmt: skip
        atomic_write(self.run_dir / "deploy.json", json.dumps(summary, indent=1).encode())
        if self.json:
            print(json.dumps(summary, indent=1))
            return
        for r in rows:
            shares = ", ".join(f"{k} {v:.0%}" for k, v in r["shares"].items() if v)
            print(
                f"{r['task']}: SR {r['SR']:.0%} over {r['trials']} trials at {summary['rate_hz']:g} Hz"
                f"{'; failures: ' + shares if shares else ''}; action entries beyond mu_bound "
                f"{r['out_of_bound']}, clipped {r['clipped']}, finger targets rate-limited {r['rate_limited']}"
            )
