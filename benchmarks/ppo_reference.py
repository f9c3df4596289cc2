"""UniBYD's PPO against a published figure: `unibyd.rl`'s actor-critic, GAE and `ppo_update` train
gymnasium's Hopper-v4 for 1M env steps with CleanRL's `ppo_continuous_action.py` hyper-parameters
(1 env, 2,048-step rollouts, 10 epochs of 32 minibatches, lr 3e-4 annealed linearly to 0, gamma
0.99, lambda 0.95, clip 0.2, value coefficient 0.5, no entropy bonus, grad norm 0.5, 64-64 networks,
log-std initialised at 0, actions clipped to the box in the env only), over 3 seeds.

The score of a seed is the mean return of the training episodes that end in the last 5 % of its
steps (CleanRL logs the episodic returns of training episodes). Published: CleanRL's docs
(`docs/rl-algorithms/ppo.md`, "ppo_continuous_action.py", MuJoCo v2, 1M steps): Hopper 2231.12 ±
656.72, Walker2d 3050.09 ± 1136.21, HalfCheetah 1822.82 ± 928.11; the same docs state v4 gives
"roughly the same performance as" v2. The script passes (exit 0) when the mean over seeds is within
`--tolerance` (10 %) of the published mean. The published spread is ~30 % of the mean, so a
3-seed mean of a correct implementation can miss a 10 % band by chance; both are printed.

What differs from CleanRL, by design of `unibyd.rl`: ELU instead of tanh hidden units; observations
normalised by the model's own running statistics, updated after each rollout (CleanRL: a gym wrapper
per step, clipped at 10); values normalised by running return statistics instead of CleanRL's reward
scaling wrapper, the value clip applied in those units.

usage: python benchmarks/ppo_reference.py [--env Hopper-v4] [--steps 1000000] [--seeds 3] [--jobs 2]
       [--clipped-log-prob]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import torch

PUBLISHED = {"Hopper": (2231.12, 656.72), "Walker2d": (3050.09, 1136.21), "HalfCheetah": (1822.82, 928.11)}
"""CleanRL ppo_continuous_action.py, MuJoCo v2, 1M steps: mean ± std of the episodic return."""


@dataclasses.dataclass(frozen=True)
class Run:
    env: str = "Hopper-v4"
    steps: int = 1_000_000
    seed: int = 1
    horizon: int = 2048
    lr: float = 3e-4
    final_share: float = 0.05
    """Score: mean return of the training episodes that end in this last share of the steps."""
    clipped_log_prob: bool = False
    """UniBYD's log-probability of the clipped action instead of CleanRL's Gaussian density."""


def train(run: Run) -> dict[str, float]:
    """Train one seed; returns its score, episodes scored and seconds."""
    import gymnasium as gym

    from unibyd.rl.networks import ActorCritic, NetworkConfig
    from unibyd.rl.ppo import PPOConfig, ppo_update
    from unibyd.rl.storage import Rollout, gae

    torch.set_num_threads(1)
    torch.manual_seed(run.seed)
    np.random.seed(run.seed)
    env = gym.wrappers.ClipAction(gym.wrappers.RecordEpisodeStatistics(gym.make(run.env)))
    obs_size, act_size = env.observation_space.shape[0], env.action_space.shape[0]  # type: ignore[index]
    net = NetworkConfig(actor=(64, 64), critic=(64, 64), init_log_std=0.0, clipped_log_prob=run.clipped_log_prob)
    model = ActorCritic(obs_size, act_size, torch.ones(obs_size, dtype=torch.bool), net)
    cfg = PPOConfig(lr=run.lr, minibatch=64, horizon=run.horizon, epochs=10, c_vf=0.5, c_bound=0.0,
                    max_grad_norm=0.5, c_bc=0.0, kl_target=None)  # fmt: skip
    opt = torch.optim.Adam(model.parameters(), lr=run.lr, eps=1e-5)
    gen = torch.Generator().manual_seed(run.seed)
    iterations = run.steps // run.horizon
    o, _ = env.reset(seed=run.seed)
    obs = torch.as_tensor(o, dtype=torch.float32)[None]
    finished: list[tuple[int, float]] = []  # (step, episodic return)
    t0, step = time.perf_counter(), 0
    for it in range(iterations):
        for g in opt.param_groups:
            g["lr"] = run.lr * (1.0 - it / iterations)
        T = run.horizon
        roll = Rollout.empty(T, 1, obs_size, act_size)
        roll.mask[:] = 1.0  # every action dimension is real
        for t in range(T):
            with torch.no_grad():
                dist, mu = model.distribution(obs)
                action = dist.sample()
                value = model.value(obs)
            o, r, term, trunc, info = env.step(action[0].numpy())
            step += 1
            reward = float(r)
            if trunc and not term:  # time-out: bootstrap from the final observation
                with torch.no_grad():
                    reward += cfg.gamma * float(model.value(torch.as_tensor(o, dtype=torch.float32)[None])[0])
            roll.obs[t], roll.actions[t], roll.mu[t] = obs, action, mu
            roll.log_probs[t], roll.values[t] = model.log_prob(dist, action).sum(-1), value
            roll.rewards[t, 0], roll.terminated[t, 0], roll.done[t, 0] = reward, bool(term), bool(term or trunc)
            if term or trunc:
                finished.append((step, float(info["episode"]["r"])))
                o, _ = env.reset()
            obs = torch.as_tensor(o, dtype=torch.float32)[None]
        with torch.no_grad():
            last = model.value(obs)
        adv, ret = gae(roll.rewards, roll.values, roll.terminated, roll.done, last, cfg.gamma, cfg.lam)
        model.value_normaliser.update(ret.reshape(-1, 1))
        batch = roll.batch(adv, ret, model.log_std)
        ppo_update(model, opt, batch, cfg, 0.0, gen)
        model.normaliser.update(roll.obs.flatten(0, 1))
    since = step * (1.0 - run.final_share)
    scored = [r for s, r in finished if s >= since]
    return {"seed": run.seed, "score": float(np.mean(scored)) if scored else math.nan, "episodes": len(scored),
            "seconds": time.perf_counter() - t0}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--env", default="Hopper-v4")
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--tolerance", type=float, default=0.10)
    ap.add_argument("--clipped-log-prob", action="store_true", help="UniBYD's clipped-action log-probability")
    args = ap.parse_args()
    runs = [Run(args.env, args.steps, s, clipped_log_prob=args.clipped_log_prob) for s in range(1, args.seeds + 1)]
    with ProcessPoolExecutor(args.jobs) as pool:
        results = list(pool.map(train, runs))
    for r in results:
        print(f"seed {r['seed']}: return {r['score']:8.1f} over {r['episodes']} final episodes, {r['seconds']:.0f} s")
    scores = np.array([r["score"] for r in results])
    mean, std = float(scores.mean()), float(scores.std())
    base = args.env.split("-")[0]
    if base not in PUBLISHED:
        print(f"{args.env}: {mean:.1f} ± {std:.1f} (no published figure to compare with)")
        return
    ref, ref_std = PUBLISHED[base]
    ok = abs(mean - ref) <= args.tolerance * ref
    print(f"{args.env}, {args.steps:,} steps, {len(scores)} seeds: {mean:.1f} ± {std:.1f}; "
          f"CleanRL published {ref:.1f} ± {ref_std:.1f} (ratio {mean / ref:.2f}) -> "
          f"{'PASS' if ok else 'FAIL'} at ±{args.tolerance:.0%}")  # fmt: skip
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
