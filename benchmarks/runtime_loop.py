"""The runtime loop's cost per tick (what must fit in the control period: 50 ms at the paper's
20 Hz), split into its parts, with the run's torch policy and its ONNX export.

Per tick: posing the measured state in the scene (`Twin.observe`: `mj_forward`, the gathers, the
observation), the safety checks (`Monitor.check` with the penetration scan), the policy (torch vs
ONNX Runtime, one observation), and decoding the action to joint targets. The simulator standing in
for the robot is not timed. Prints median and 99th-percentile milliseconds over the episode.

usage: python benchmarks/runtime_loop.py --run RUN [--checkpoint best] [--ticks 300]
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import torch

warnings.filterwarnings("ignore")


def main() -> None:
    from unibyd.deploy.cli import expert_observations
    from unibyd.deploy.export import OnnxPolicy, export_onnx
    from unibyd.deploy.robot import SimRobot
    from unibyd.deploy.safety import Monitor, SafetyConfig
    from unibyd.deploy.twin import Twin
    from unibyd.mdp.actions import ActionSpace
    from unibyd.rl.load import load_run

    p = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    p.add_argument("--run", type=Path, required=True)
    p.add_argument("--checkpoint", default="best", choices=["best", "last"])
    p.add_argument("--ticks", type=int, default=300)
    args = p.parse_args()
    torch.set_num_threads(1)
    run = load_run(args.run, args.checkpoint)
    task = run.tasks[0]
    with tempfile.TemporaryDirectory() as tmp:
        onnx_path = Path(tmp) / "policy.onnx"
        export_onnx(run, onnx_path, expert_observations(run, 8))
        onnx = OnnxPolicy(onnx_path)
        robot, twin = SimRobot(task), Twin(task, run.cfg.env.obs)
        monitor = Monitor(task, SafetyConfig())
        actions = ActionSpace(task.scene, run.cfg.env.action, task.targets.dt)
        robot.reset(task.targets.states[0])
        times: dict[str, list[float]] = {k: [] for k in ("observe", "checks", "torch policy", "onnx policy", "decode")}
        frames = min(args.ticks, task.num_frames - 1)
        for t in range(frames):
            reading = robot.read()
            t0 = time.perf_counter()
            obs = twin.observe(reading, t)
            t1 = time.perf_counter()
            monitor.check(twin.tensors, twin.penetration(), t)
            t2 = time.perf_counter()
            with torch.no_grad():
                action = run.model.act(obs, deterministic=True)[0]
            t3 = time.perf_counter()
            onnx(obs)
            t4 = time.perf_counter()
            ctrl = actions.decode(action, {s: h.wrist_qpos for s, h in twin.tensors.hands.items()})[0]
            t5 = time.perf_counter()
            for k, dt in zip(times, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4), strict=True):
                times[k].append(dt * 1000)
            robot.send({side: ctrl[ids].numpy() for side, ids in robot._acts.items()})
    print(f"{task.name}: {frames} ticks, control period {1000 * task.targets.dt:.1f} ms (1 thread)")
    for k, v in times.items():
        print(f"  {k:13s} median {np.median(v):6.2f} ms   p99 {np.percentile(v, 99):6.2f} ms")
    loop_torch = np.array(times["observe"]) + times["checks"] + np.array(times["torch policy"]) + times["decode"]
    loop_onnx = np.array(times["observe"]) + times["checks"] + np.array(times["onnx policy"]) + times["decode"]
    print(f"  tick (torch)  median {np.median(loop_torch):6.2f} ms   p99 {np.percentile(loop_torch, 99):6.2f} ms")
    print(f"  tick (onnx)   median {np.median(loop_onnx):6.2f} ms   p99 {np.percentile(loop_onnx, 99):6.2f} ms")
    print(f"  ONNX / torch policy time: {np.median(times['onnx policy']) / np.median(times['torch policy']):.2f}")


if __name__ == "__main__":
    main()
