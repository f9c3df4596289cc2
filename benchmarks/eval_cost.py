"""What the paper's 1,000 evaluation trials cost: `rl.evaluate.evaluate` of the expert's own actions
(the Retarget replay) and of an untrained policy on the synthetic gripper lift, at 100 and 1,000
trials, with the default perturbations (protocol 2) and unperturbed (`EvalConfig.nominal`), in one
run: seconds, trials/s, env steps/s, and the ratio of 1,000 to 100 trials. Time it with nothing else
running.

usage: python benchmarks/eval_cost.py [--threads 1] [--batch 256]
"""

from __future__ import annotations

import argparse
import time
import warnings

import torch

warnings.filterwarnings("ignore")


def main() -> None:
    from unibyd.hands.load import load_hand
    from unibyd.human.prepare import prepare_demo
    from unibyd.human.synth import synthesize
    from unibyd.mdp.env import TaskVecEnv
    from unibyd.mdp.task import Task
    from unibyd.retarget.pipeline import RetargetConfig, retarget_demo
    from unibyd.rl.evaluate import EvalConfig, evaluate
    from unibyd.rl.networks import ActorCritic
    from unibyd.sim.table import table_of

    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=1, help="simulation threads (a bench entry uses 1)")
    ap.add_argument("--batch", type=int, default=256, help="trials side by side")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    demo = synthesize("lift", seed=0)
    hands = {"right": load_hand("parallel_gripper")}
    expert, _ = retarget_demo(demo, hands, RetargetConfig(fps=30.0))
    prepared = prepare_demo(demo, fps=30.0, side="right")
    shape = prepared.shape()
    task = Task.build("lift/parallel_gripper", hands, expert, shape, table_of(prepared, shape))
    factory = lambda n: TaskVecEnv([task], n, nthread=args.threads)
    probe = factory(1)
    torch.manual_seed(0)
    model = ActorCritic(probe.obs_size, probe.action_size, probe.layout.norm_mask)
    print(f"task: synthetic lift, parallel gripper, window {task.num_frames - 1} steps; "
          f"{args.threads} thread(s), batches of {args.batch}")  # fmt: skip
    print(f"{'who':10s} {'protocol':9s} {'trials':>6s} {'seconds':>8s} {'trials/s':>9s} {'steps/s':>8s} {'SR':>6s}")
    for who, policy in (("expert", None), ("untrained", model)):
        for name, make in (("2", lambda k: EvalConfig(trials=k, batch=args.batch)),
                           ("nominal", lambda k: EvalConfig.nominal(k, batch=args.batch))):  # fmt: skip
            secs = {}
            for trials in (100, 1000):
                t0 = time.perf_counter()
                res = evaluate(policy, factory, make(trials))
                secs[trials] = time.perf_counter() - t0
                steps = int(res.lengths.sum())
                print(f"{who:10s} {name:9s} {trials:6d} {secs[trials]:8.1f} {trials / secs[trials]:9.1f} "
                      f"{steps / secs[trials]:8.0f} {res.metrics.sr:6.3f}")  # fmt: skip
            print(f"{'':10s} {name:9s} 1,000 / 100 trials: {secs[1000] / secs[100]:.2f}x the time")


if __name__ == "__main__":
    main()
