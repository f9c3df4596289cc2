"""The training loop: collect an epoch (horizon x envs) with the curriculum's schedule, update with
dynamic PPO, advance the curriculum, log, checkpoint.

The trainer owns the epoch counter that drives the curriculum (`beta`, support gains, reward weights,
`S(t)`, entropy coefficient), and logs them all with every reward term (`metrics.jsonl` in the run
folder, one JSON object per epoch), the policy mean's distance to the expert's action
(`policy/expert_gap`, mean |mu - a^E| over the real action dimensions, beside `policy/expert_abs`,
mean |a^E|: a policy that has learned nothing from the expert has a gap as large as the actions), the
samples so far and the wall-clock seconds of training and evaluation (`time/elapsed`, over resumes).

Checkpoints (`checkpoint.pt`, written atomically) hold the model (normaliser included), optimiser,
curriculum, epoch, reward history and random-generator states; `Trainer.load` continues the same
curriculum. The envs are not in the checkpoint: a resumed run starts fresh episodes.

Data-parallel training (`comm`, `rl.distributed`, started by `torchrun`): one `Trainer` per process
on its own envs (seeded apart), gradients, advantage and observation statistics all-reduced, the
curriculum fed every process's episodes and the early stop the mean reward over all of them, so every
rank holds the same model, curriculum and stop decision; rank 0 alone logs, evaluates and writes
checkpoints.
"""

from __future__ import annotations

import dataclasses
import io
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import torch
import tyro

from unibyd.config_io import from_dict
from unibyd.fileio import atomic_write
from unibyd.mdp.actions import exploration_std
from unibyd.mdp.curriculum import Curriculum, CurriculumConfig
from unibyd.mdp.env import EnvConfig, TaskVecEnv
from unibyd.mdp.observations import ObsLayout
from unibyd.mdp.task import Task
from unibyd.rl.distributed import Collective, Local
from unibyd.rl.early_stop import EarlyStopConfig, should_stop
from unibyd.rl.networks import ActorCritic, NetworkConfig, ResidualActorCritic, load_model
from unibyd.rl.ppo import PPOConfig, ppo_update
from unibyd.rl.run_log import RunLog
from unibyd.rl.select_best import Candidates, candidate_path, score, select_best
from unibyd.rl.storage import Rollout, gae
from unibyd.sim.backend import SimName

if TYPE_CHECKING:
    from unibyd.rl.evaluate import EvalConfig

CHECKPOINT = "checkpoint.pt"
BEST = "best.pt"
SNAPSHOTS = "snapshots"


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Everything about a training run."""

    env: EnvConfig = EnvConfig()
    ppo: PPOConfig = PPOConfig()
    network: NetworkConfig = NetworkConfig()
    curriculum: CurriculumConfig = CurriculumConfig()
    early_stop: EarlyStopConfig = EarlyStopConfig()
    num_envs: int = 64
    """Envs per task."""
    max_epochs: Annotated[int, tyro.conf.arg(aliases=("--max-epochs",))] = 500
    """Training epochs at most (one rollout of `ppo.horizon` steps per env and its updates each)."""
    max_minutes: Annotated[float | None, tyro.conf.arg(aliases=("--max-minutes",))] = None
    """Stop after this much training time [min] (`time/elapsed`: training and periodic evaluation,
    summed over resumes), whichever of it and `max_epochs` comes first; None: epochs only."""
    seed: int = 0
    """Seed of the policy's initialisation, the rollouts' noise and the episodes' start frames."""
    checkpoint_every: int = 10
    """Epochs between checkpoints (and at the end)."""
    nthread: int | None = None
    """Simulation threads (default: all cores)."""
    base_policy: Path | None = None
    """ManipTrans's second stage: the checkpoint of a hand-only imitator (trained on the task without
    its object, `unibyd train --hand-only`) that the policy learns a residual on
    (`networks.ResidualActorCritic`); None: a plain policy."""
    sim: Annotated[SimName, tyro.conf.arg(aliases=("--sim",))] = "cpu"
    """Simulation backend: `cpu` (native MuJoCo) or `warp` (MuJoCo Warp, the `warp` extra; a GPU when
    there is one)."""
    torch_threads: int | None = None
    """Torch intra-op threads (default: torch's choice); 1 when several runs share a machine."""
    eval_every: int = 25
    """Epochs between evaluations (the paper's protocol, `rl.evaluate`); 0: never. The best
    evaluation SR's model is kept as `best.pt` (training SR is inflated while beta > 0)."""
    snapshot_epochs: tuple[int, ...] = ()
    """Also keep the checkpoint of these epochs (`RUN/snapshots/epoch<e>.pt`): rollouts at chosen epochs
    (the benchmark's epoch figure, `unibyd bench report --videos`)."""
    eval_trials: int = 16
    """Perturbed trials per task and evaluation."""
    keep_top: int = 3
    """Periodic checkpoints kept as candidates for `best.pt` (`rl.select_best`): the `keep_top` best
    periodic evaluations, re-evaluated with the last checkpoint on `select_trials` trials when
    training ends; 0: `best.pt` is the first highest periodic SR."""
    select_trials: int = 64
    """Perturbed trials per task for each candidate in that selection."""
    tensorboard: bool = True
    """Also log every metric to TensorBoard (`RUN/tb/`, x axis: env steps) when the `tensorboard`
    package is installed (`pip install 'unibyd[tensorboard]'`); without it a note is printed once."""


def build_model(layout: ObsLayout, action_size: int, cfg: TrainConfig, load_base: bool = True) -> ActorCritic:
    """The run's policy: an `ActorCritic`, or with `cfg.base_policy` a `ResidualActorCritic` on that
    checkpoint's policy (its weights loaded when `load_base`; else only its shape, from its file
    when it is there, else `cfg.network`, for a state dict that holds the base already)."""
    init_std = exploration_std(cfg.env.action)
    if cfg.base_policy is None:
        return ActorCritic(layout.size, action_size, layout.norm_mask, cfg.network, init_std)
    path = Path(cfg.base_policy)
    state = torch.load(path, weights_only=False) if path.exists() else None
    if state is None and load_base:
        raise FileNotFoundError(f"no base policy checkpoint at {path}")
    network = cfg.network
    if state is not None and "config" in state:
        network = from_dict(NetworkConfig, state["config"]["network"])
    base = ActorCritic(layout.size, action_size, layout.norm_mask, network)
    if load_base and state is not None:
        load_model(base, state["model"], path)
    base.eval()
    return ResidualActorCritic(
        base, layout.hand_columns(), layout.size, action_size, layout.norm_mask, cfg.network, init_std
    )


class Trainer:
    """A training run over `tasks` (one policy across all of them)."""

    def __init__(
        self,
        tasks: Sequence[Task],
        cfg: TrainConfig = TrainConfig(),
        run_dir: Path | None = None,
        is_writer: bool = True,
        comm: Local | None = None,
    ) -> None:
        self.comm = comm = comm or Local()
        torch.manual_seed(cfg.seed)
        if cfg.torch_threads is not None:
            torch.set_num_threads(cfg.torch_threads)
        self.cfg = cfg
        self.run_dir = run_dir
        self.is_writer = is_writer and comm.is_writer and run_dir is not None
        env_cfg = dataclasses.replace(cfg.env, seed=cfg.seed + 7919 * comm.rank)
        self.env = TaskVecEnv(tasks, cfg.num_envs, env_cfg, sim=cfg.sim, nthread=cfg.nthread)
        self.model = build_model(self.env.layout, self.env.action_size, cfg)
        if isinstance(comm, Collective):
            comm.broadcast(self.model)  # one initial model everywhere
        self.optimiser = torch.optim.Adam(self.model.parameters(), lr=cfg.ppo.lr)
        self.curriculum = Curriculum(dataclasses.replace(cfg.curriculum, horizon=cfg.ppo.horizon))
        self.generator = torch.Generator().manual_seed(cfg.seed)
        self.epoch = 0
        self.history: list[float] = []  # mean reward per step, per epoch
        self.best_sr = -1.0  # best evaluation SR so far (-1: none yet)
        self.candidates = Candidates(cfg.keep_top)
        self.elapsed = 0.0  # seconds of training and evaluation so far, over resumes
        self.log = RunLog(run_dir, cfg.tensorboard) if self.is_writer and run_dir is not None else None
        self.obs = self.env.reset()
        n = self.env.num_envs
        self._return, self._length = torch.zeros(n), torch.zeros(n)

    # ------------------------------------------------------------------------------- one epoch

    def collect(self) -> tuple[Rollout, dict[str, float]]:
        """One horizon of experience in every env under the current schedule."""
        cfg, env, n = self.cfg.ppo, self.env, self.env.num_envs
        schedule = self.curriculum.schedule()
        env.schedule = schedule
        roll = Rollout.empty(cfg.horizon, n, env.obs_size, env.action_size)
        mask = env.action_mask.float()
        terms: dict[str, float] = {}
        ended_returns, ended_lengths, successes = [], [], []
        failures: dict[str, int] = {}
        for t in range(cfg.horizon):
            obs = self.obs
            with torch.no_grad():
                dist, mu = self.model.distribution(obs)
                action = dist.sample()
                value = self.model.value(obs)
            out = env.step(action)
            with torch.no_grad():
                log_prob = (self.model.log_prob(dist, out.stored_action) * mask).sum(-1)
                reward = out.reward.clone()
                if out.truncated.any():  # time-out: bootstrap from the observation before the reset
                    reward[out.truncated] += cfg.gamma * self.model.value(out.final_obs[out.truncated])
            roll.obs[t], roll.actions[t], roll.mu[t], roll.mask[t] = obs, out.stored_action, mu, mask
            roll.expert[t] = out.expert_action
            roll.log_probs[t], roll.values[t] = log_prob, value
            roll.rewards[t], roll.terminated[t], roll.done[t] = reward, out.terminated, out.done
            for k, v in out.terms.items():
                terms[k] = terms.get(k, 0.0) + float(v.mean()) / cfg.horizon
            self._return += out.reward
            self._length += 1
            done = out.done
            if done.any():
                ended_returns += self._return[done].tolist()
                ended_lengths += self._length[done].tolist()
                successes += out.success[done].tolist()
                for k, v in out.failures.items():
                    failures[k] = failures.get(k, 0) + int(v.sum())
                self._return[done], self._length[done] = 0.0, 0.0
            self.obs = out.obs
        self.curriculum.record(self.comm.gather(torch.tensor(successes, dtype=torch.bool)).tolist())
        stats = {f"reward/{k}": v for k, v in terms.items()}
        stats["reward/total"] = float(self.comm.mean(roll.rewards.mean()))
        stats["episodes"] = float(len(successes))
        if successes:
            stats["episode/success"] = sum(successes) / len(successes)
            stats["episode/return"] = sum(ended_returns) / len(ended_returns)
            stats["episode/length"] = sum(ended_lengths) / len(ended_lengths)
            # share of the ended episodes that a criterion failed (several can fail one episode)
            stats |= {f"failure/{k}": v / len(successes) for k, v in sorted(failures.items())}
        for k, v in dataclasses.asdict(schedule).items():
            stats[f"schedule/{k}"] = float(v)
        real = roll.mask.bool()
        stats["policy/expert_gap"] = float((roll.mu - roll.expert).abs()[real].mean())
        stats["policy/expert_abs"] = float(roll.expert.abs()[real].mean())
        return roll, stats

    def update(self, roll: Rollout) -> dict[str, float]:
        """Dynamic PPO on one rollout. The normaliser takes in the rollout's observations afterwards,
        so the update sees the statistics the actions were sampled under (ratio 1 at its start)."""
        cfg = self.cfg.ppo
        with torch.no_grad():
            last_value = self.model.value(self.obs)
        adv, returns = gae(roll.rewards, roll.values, roll.terminated, roll.done, last_value, cfg.gamma, cfg.lam)
        self.model.value_normaliser.update(returns.reshape(-1, 1), self.comm)
        batch = roll.batch(adv, returns, self.model.log_std)
        schedule = self.curriculum.schedule()
        shadow = self.cfg.env.shadow
        bc = cfg.c_bc * schedule.beta if shadow.enabled and shadow.blend else 0.0
        stats = ppo_update(self.model, self.optimiser, batch, cfg, schedule.entropy, self.generator, self.comm, bc)
        self.model.normaliser.update(roll.obs.flatten(0, 1), self.comm)
        real = self.env.action_mask.reshape(-1, self.env.action_size).any(0)
        return {f"loss/{k}": v for k, v in stats.items()} | {
            "policy/std": float(self.model.log_std.detach().exp()[real].mean())
        }

    def train_epoch(self) -> dict[str, Any]:
        t0 = time.perf_counter()
        roll, stats = self.collect()
        t1 = time.perf_counter()
        stats |= self.update(roll)
        samples = roll.rewards.numel()
        self.curriculum.end_epoch(samples * self.comm.world)
        self.epoch += 1
        self.history.append(stats["reward/total"])
        dt = time.perf_counter() - t0
        stats |= {
            "epoch": self.epoch, "samples": self.curriculum.samples, "sr_window": self.curriculum.success_rate,
            "fps": samples / dt, "time/collect": t1 - t0, "time/update": dt - (t1 - t0),
            "sim/diverged": self.env.diverged_count,
        }  # fmt: skip
        return stats

    # ------------------------------------------------------------------------------ the run

    def run(self, epochs: int | None = None, progress: bool = True) -> list[dict[str, Any]]:
        """Train until `epochs` more (default: up to `max_epochs`) or the early stop; checkpoints and
        logs into the run folder."""
        from tqdm import tqdm

        last = self.cfg.max_epochs if epochs is None else self.epoch + epochs
        logs = []
        bar = tqdm(total=last - self.epoch, desc="train", unit="epoch", disable=not progress)
        if self.log is not None:
            self.log.open(self.curriculum.samples)  # a resumed run purges from its checkpoint's step on
        while self.epoch < last:
            t0 = time.perf_counter()
            stats = self.train_epoch()
            if self.cfg.eval_every and self.epoch % self.cfg.eval_every == 0 and self.comm.is_writer:
                stats |= self.evaluate_and_keep_best()
            self.elapsed += time.perf_counter() - t0
            stats["time/elapsed"] = self.elapsed
            logs.append(stats)
            if self.log is not None:
                self.log.write(stats)
            s = self.curriculum.schedule()
            phase = "imitation" if s.strict else ("annealing" if s.w_imi > self.cfg.curriculum.w_imi_min else "goal")
            bar.set_postfix(SR=f"{stats['sr_window']:.2f}", R=f"{stats['reward/total']:.2f}", beta=f"{s.beta:.2f}",
                            phase=phase, fps=f"{stats['fps']:.0f}")  # fmt: skip
            bar.update()
            if self.epoch % self.cfg.checkpoint_every == 0:
                self.save()
            if self.epoch in self.cfg.snapshot_epochs and self.is_writer and self.run_dir is not None:
                self.save(self.run_dir / SNAPSHOTS / f"epoch{self.epoch}.pt")
            if should_stop(self.history, self.epoch, self.cfg.early_stop):
                break
            if self.comm.any(self.cfg.max_minutes is not None and self.elapsed >= 60.0 * self.cfg.max_minutes):
                break
        bar.close()
        self.save()
        if self.log is not None:
            self.log.close()
        if self.cfg.keep_top > 0 and self.cfg.eval_every:
            select_best(self)  # the writer's; `best.pt` from the candidates and the last checkpoint
        return logs

    def evaluate_policy(self, cfg: EvalConfig) -> dict[str, float]:
        """SR, SR_2cm, PE_cm, OE_deg, lasted of the current policy under `cfg` (mean over tasks)."""
        from unibyd.rl.evaluate import evaluate, mean_over_tasks

        results = []
        for g in self.env.groups:
            factory = lambda n, task=g.task: TaskVecEnv(
                [task], n, self.env.cfg, sim=self.cfg.sim, nthread=self.cfg.nthread
            )
            results.append(evaluate(self.model, factory, cfg).as_dict())
        return mean_over_tasks(results)

    def evaluate_and_keep_best(self) -> dict[str, float]:
        """The periodic evaluation (`eval/...`): writes `best.pt` when the SR beats the best so far,
        and a candidate checkpoint when it ranks among the `keep_top` (`rl.select_best`)."""
        from unibyd.rl.evaluate import EvalConfig

        result = self.evaluate_policy(EvalConfig(trials=self.cfg.eval_trials, seed=self.epoch, stream="periodic"))
        out = {f"eval/{k}": v for k, v in result.items()}
        run_dir = self.run_dir if self.is_writer else None
        if out["eval/SR"] > self.best_sr or self.best_sr < 0:
            self.best_sr = out["eval/SR"]
            if run_dir is not None:
                self.save(run_dir / BEST)
        kept, dropped = self.candidates.offer(score(result), self.epoch)
        if run_dir is not None:
            for epoch in dropped:
                candidate_path(run_dir, epoch).unlink(missing_ok=True)
            if kept:
                self.save(candidate_path(run_dir, self.epoch))
        return out | {"eval/best_SR": self.best_sr}

    # ------------------------------------------------------------------------ checkpoints

    def state_dict(self) -> dict[str, Any]:
        return {
            "model": self.model.state_dict(), "optimiser": self.optimiser.state_dict(),
            "curriculum": self.curriculum.state_dict(), "epoch": self.epoch, "history": list(self.history),
            "rng": torch.get_rng_state(), "generator": self.generator.get_state(),
            "env_generator": self.env.gen.get_state(), "config": dataclasses.asdict(self.cfg), "best_sr": self.best_sr,
            "elapsed": self.elapsed, "candidates": self.candidates.to_list(),
        }  # fmt: skip

    def load_state_dict(self, state: dict[str, Any]) -> None:
        load_model(self.model, state["model"], "checkpoint")
        self.optimiser.load_state_dict(state["optimiser"])
        self.curriculum.load_state_dict(state["curriculum"])
        self.epoch, self.history = int(state["epoch"]), list(state["history"])
        self.best_sr = float(state.get("best_sr", -1.0))
        self.candidates = Candidates.from_list(self.cfg.keep_top, state.get("candidates", []))
        self.elapsed = float(state.get("elapsed", 0.0))
        torch.set_rng_state(state["rng"])
        self.generator.set_state(state["generator"])
        self.env.gen.set_state(state["env_generator"])
        if self.comm.rank:  # the checkpoint holds rank 0's env generator: keep this rank's starts apart
            self.env.gen.manual_seed(self.cfg.seed + 7919 * self.comm.rank + self.epoch)
        self.obs = self.env.reset()

    def save(self, path: Path | None = None) -> Path | None:
        """Write the checkpoint atomically (`run_dir/checkpoint.pt` by default); only the writer writes."""
        if path is None:
            if not self.is_writer or self.run_dir is None:
                return None
            path = self.run_dir / CHECKPOINT
        buf = io.BytesIO()
        torch.save(self.state_dict(), buf)
        return atomic_write(path, buf.getvalue())

    def load(self, path: Path | None = None) -> None:
        """Continue from a checkpoint (`run_dir/checkpoint.pt` by default)."""
        path = path or (self.run_dir / CHECKPOINT if self.run_dir else None)
        if path is None or not Path(path).exists():
            raise FileNotFoundError(f"no checkpoint at {path}")
        self.load_state_dict(torch.load(path, weights_only=False))
        if self.log is not None:
            self.log.truncate_after(self.epoch)  # what a killed run logged after its checkpoint
