"""`TaskVecEnv`: the batched task MDP (tensors in, tensors out) over one or several tasks and hands.

Envs are grouped by task (one simulation backend per task); observations and actions have the same
size for every hand (`observations`, `actions`), so a batch can mix hands and tasks behind one
interface and one network. Per step, for an env at trajectory frame `t`:

1. the policy's action `Δa^π` (clipped to [-1, 1]) is blended with the expert's `Δa^E` (towards frame
   `t + 1`) by the schedule's `beta`, decoded into actuator targets, and the object support pulls the
   object towards the expert's frame `t + 1` with share `beta` (shadow engine, training only);
2. one control step; the env is now at frame `t + 1`, where rewards and terminations are evaluated
   against the expert;
3. envs whose episode ended are reset at once (same-step auto-reset): `obs` is the first observation
   of the new episode, `final_obs` the last one of the old (for bootstrapping time-outs).

`terminated` (failure, or success at the trajectory's end: no bootstrap) and `truncated` (the
`max_episode_steps` time-out: bootstrap from `final_obs`) are kept apart.

Training episodes start at a uniformly random frame (paper's appendix) up to `_Group.last_start`,
which leaves every episode `t_min + T_stable` steps before it can succeed; evaluation episodes
(`Schedule.evaluation()`) at frame 0, with the policy alone and the fixed PE/OE test.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable, Sequence

import numpy as np
import torch
from torch import Tensor

from unibyd.mdp import rewards as R
from unibyd.mdp import terminations as T
from unibyd.mdp.actions import ActionConfig, ActionSpace, blend
from unibyd.mdp.curriculum import Curriculum, Schedule
from unibyd.mdp.observations import ObsBuilder, ObsConfig, ObsLayout
from unibyd.mdp.proximity import TipProximity
from unibyd.mdp.shadow import ShadowConfig, support_share
from unibyd.mdp.targets import HandTargets
from unibyd.mdp.task import Task
from unibyd.sim.backend import SimName, make_backend
from unibyd.sim.quat import quat_angle
from unibyd.sim.support import ObjectTarget
from unibyd.sim.tensors import SimTensors


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Everything about the task MDP of a run."""

    obs: ObsConfig = ObsConfig()
    action: ActionConfig = ActionConfig()
    reward: R.RewardConfig = R.RewardConfig()
    termination: T.TerminationConfig = T.TerminationConfig()
    shadow: ShadowConfig = ShadowConfig()
    max_episode_steps: int | None = None
    """Time-out [steps] of a training episode (None: until the trajectory ends)."""
    random_start: bool = True
    """Training episodes start at a random frame (else frame 0)."""
    start_zero: float = 0.0
    """With `random_start`: the share of training episodes that start at frame 0, where every
    evaluation trial starts, instead of at a uniformly random frame (0: the paper's uniform starts;
    with 667 frames frame 0 then gets 0.15 % of them)."""
    seed: int = 0
    """Seed of the start frames."""


@dataclasses.dataclass
class StepResult:
    """One step of N envs."""

    obs: Tensor  # (N, O) after auto-reset
    reward: Tensor  # (N,) R = w_imi R_imitation + w_goal R_goal
    terminated: Tensor  # (N,) bool: failure or success
    truncated: Tensor  # (N,) bool: time-out
    success: Tensor  # (N,) bool: the episode ended successfully at this step
    final_obs: Tensor  # (N, O) observation before the reset (meaningful where an episode ended)
    stored_action: Tensor  # (N, A) the action PPO should store (`ShadowConfig.stored_action`)
    expert_action: Tensor  # (N, A) `Δa^E` of this step
    terms: dict[str, Tensor]  # name -> (N,) each weighted imitation term, `goal`, `imitation`
    pe: Tensor  # (N,) object position error [m] against the expert at this step
    oe: Tensor  # (N,) [rad]
    diverged: Tensor  # (N,) bool: the simulation diverged (the episode ended as a failure)
    failures: dict[str, Tensor] = dataclasses.field(default_factory=dict)
    """Criterion name -> (N,) bool: the criterion held where an episode failed at this step (several
    may hold at once): `object`, `fingertip`, `unintended_contact`, `too_few_contacts`, `runaway`,
    `diverged` in training; `evaluation` (PE > 3 cm or OE > 30 deg) and `diverged` in evaluation."""

    @property
    def done(self) -> Tensor:
        return self.terminated | self.truncated


@dataclasses.dataclass(frozen=True)
class ObsNoise:
    """Observation noise of an evaluation (`rl.evaluate`): added to what the policy observes, not to
    the physics. `obj_pos` (N, T, 3) [m] to the object's position and `joint_pos` side -> (N, T, J)
    to the finger joints, indexed by each env's step in its episode (the last row beyond T)."""

    obj_pos: Tensor
    joint_pos: dict[str, Tensor]

    def apply(self, sim: SimTensors, steps: Tensor, rows: Tensor | None = None) -> SimTensors:
        """A copy of `sim` (the envs `rows`, default all) as observed at episode steps `steps` (K,)."""
        r = torch.arange(len(steps)) if rows is None else rows
        k = steps.clamp(max=self.obj_pos.shape[1] - 1)
        hands = {
            side: dataclasses.replace(h, joint_pos=h.joint_pos + self.joint_pos[side][r, k])
            for side, h in sim.hands.items()
        }
        return dataclasses.replace(sim, hands=hands, obj_pos=sim.obj_pos + self.obj_pos[r, k])


def _at(h: HandTargets, frame: Tensor) -> HandTargets:
    return HandTargets(*(getattr(h, f.name)[frame] for f in dataclasses.fields(h)))


class _Group:
    """The envs of one task."""

    def __init__(self, task: Task, n: int, cfg: EnvConfig, sim: SimName, nthread: int | None, gen: torch.Generator):
        self.task, self.n, self.cfg, self.gen = task, n, cfg, gen
        self.e = task.targets
        self.backend = make_backend(task.scene, n, sim, nthread=nthread, support=cfg.shadow.gains)
        self.actions = ActionSpace(task.scene, cfg.action, self.e.dt)
        self.obs = ObsBuilder(task.scene, self.e, cfg.obs)
        clipped = self.actions.clipped_steps({s: h.wrist_qpos for s, h in self.e.hands.items()})
        if clipped:
            warnings.warn(
                f"task {task.name!r}: in {clipped} of {self.e.num_frames - 1} steps the expert's wrist moves "
                f"farther than a full action (wrist_speed {cfg.action.wrist_speed} m/s, wrist_ang_speed "
                f"{cfg.action.wrist_ang_speed} rad/s); its clipped actions lag the expert there: raise "
                "--env.action.wrist-speed / --env.action.wrist-ang-speed",
                stacklevel=3,
            )
        self.roles = {side: hand.fingertip_roles for side, hand in task.scene.hands.items()}
        self.expert_touch = {
            side: T.expert_touching(h.contacts, h.tip_distance, h.tiplink_distance, cfg.termination, 1.0 / self.e.dt)
            for side, h in self.e.hands.items()
        }
        self.n_min = cfg.termination.n_min_one_hand if len(self.roles) == 1 else cfg.termination.n_min_two_hands
        lift = cfg.termination.contact_lifted
        self.grasp_needed = (
            T.lifted_frames(self.e.obj_pos, lift) if lift > 0 else torch.ones(self.e.num_frames, dtype=torch.bool)
        )
        self.t_max = self.e.num_frames
        c = cfg.termination
        latest = self.t_max - 1 - c.t_stable - (c.t_min + c.t_stable)
        self.last_start = max(latest, 0)
        """The latest start frame of a training episode: the one from which the episode lasts
        `t_min + T_stable` steps before it can succeed (`C_suc` holds from frame `T_max - 1 - T_stable`),
        so every episode has `T_stable + 1` steps at which its failure criteria are checked: an episode
        that cannot fail would count as a success in the recent `SR` and earn the goal reward."""
        if latest < 0:
            warnings.warn(
                f"task {task.name!r}: {self.t_max} frames are too few for an episode to fail before it succeeds "
                f"(t_min {c.t_min} + 2 T_stable {2 * c.t_stable} + 1): its training episodes all succeed",
                stacklevel=3,
            )
        self.frame = torch.zeros(n, dtype=torch.long)
        self.steps = torch.zeros(n, dtype=torch.long)
        self.supporting = False  # the backend's support is switched on
        self.has_object = task.scene.object_qpos >= 0
        # the gravity and friction curricula (ManipTrans's) act on the object through these
        self.object_weight = (
            float(task.scene.model.body_subtreemass[task.scene.object_body]) * float(-task.scene.model.opt.gravity[2])
            if self.has_object
            else 0.0
        )
        self.object_geoms = task.scene.object_geoms
        self._proximity: TipProximity | None = None  # built at its first use (the contact count)
        self.friction0 = self._spec_friction(task) if self.has_object else None
        self.lift_now = 0.0
        self.obs_noise: ObsNoise | None = None  # an evaluation's observation noise

    def start_frames(self, k: int, schedule: Schedule) -> Tensor:
        if not (schedule.training and self.cfg.random_start):
            return torch.zeros(k, dtype=torch.long)
        frames = torch.randint(0, self.last_start + 1, (k,), generator=self.gen)
        if self.cfg.start_zero > 0:  # drawn only then, so the default's starts stay as they were
            frames[torch.rand(k, generator=self.gen) < self.cfg.start_zero] = 0
        return frames

    def reset(self, ids: Tensor, schedule: Schedule) -> None:
        frames = self.start_frames(len(ids), schedule)
        self.backend.reset(ids, self.e.states[frames])
        self.frame[ids], self.steps[ids] = frames, 0

    def observe(self) -> Tensor:
        sim = self.backend.tensors
        return self.obs(sim if self.obs_noise is None else self.obs_noise.apply(sim, self.steps), self.frame)

    def wrist_qpos(self) -> dict[str, Tensor]:
        return {side: h.wrist_qpos.clone() for side, h in self.backend.tensors.hands.items()}

    def expert_action(self, wq: dict[str, Tensor] | None = None) -> Tensor:
        """`Δa^E` (n, A) of the envs' current frames (towards frame t + 1), from the wrist joints `wq`
        (default: the envs' current ones)."""
        nxt = (self.frame + 1).clamp(max=self.t_max - 1)
        wq = self.wrist_qpos() if wq is None else wq
        return self.actions.encode(
            {s: h.wrist_qpos[nxt] for s, h in self.e.hands.items()},
            {s: h.finger_ctrl[nxt] for s, h in self.e.hands.items()},
            wq,
        )

    def step(self, action: Tensor, schedule: Schedule) -> StepResult:
        cfg, e = self.cfg, self.e
        policy = action.clamp(-1.0, 1.0)
        shadow = cfg.shadow.enabled and schedule.training
        beta = schedule.beta if shadow else 0.0
        mix = beta if cfg.shadow.blend else 0.0  # the expert's share of the executed action
        wq = self.wrist_qpos()
        expert = self.expert_action(wq)
        executed = blend(policy, expert, mix) if mix > 0 else policy
        self.backend.set_ctrl(self.actions.decode(executed, wq))
        nxt = (self.frame + 1).clamp(max=self.t_max - 1)
        support = support_share(beta, cfg.shadow) if cfg.shadow.support else 0.0
        if self.backend.support is not None and (support > 0 or self.supporting):
            target = ObjectTarget(e.obj_pos[nxt], e.obj_quat[nxt], e.obj_linvel[nxt], e.obj_angvel[nxt])
            self.backend.set_object_support(target, support)
            self.supporting = support > 0
        self._physics_curricula(schedule)
        diverged = self.backend.step()
        self.frame, self.steps = nxt, self.steps + 1
        sim, f = self.backend.tensors, self.frame
        terms: dict[str, Tensor] = {}
        for side, h in sim.hands.items():
            for k, v in R.hand_rewards(h, _at(e.hands[side], f), self.roles[side], cfg.reward).items():
                terms[k] = terms[k] + v if k in terms else v
        if self.has_object:
            terms |= R.object_rewards(
                sim.obj_pos, sim.obj_quat, sim.obj_linvel, sim.obj_angvel,
                e.obj_pos[f], e.obj_quat[f], e.obj_linvel[f], e.obj_angvel[f], cfg.reward,
            )  # fmt: skip
        if mix > 0:
            terms["action"] = R.action_reward(policy, expert, self.actions.mask, mix, cfg.reward)
        imitation = torch.stack(list(terms.values())).sum(0)
        if self.has_object:
            pe, oe = (sim.obj_pos - e.obj_pos[f]).norm(dim=-1), quat_angle(sim.obj_quat, e.obj_quat[f])
        else:  # a hand-only task (ManipTrans's first stage): no object to be off its path
            pe, oe = torch.zeros(self.n), torch.zeros(self.n)
        failures = self._failures(pe, oe, schedule) | {"diverged": diverged}
        failed = torch.stack(list(failures.values())).any(0)
        if schedule.training:
            success = T.episode_succeeds(f, self.t_max, failed, cfg.termination.t_stable)
        else:
            success = (f >= self.t_max - 1) & ~failed
        terminated = failed | success
        truncated = torch.zeros_like(terminated)
        if cfg.max_episode_steps is not None and schedule.training:
            truncated = (self.steps >= cfg.max_episode_steps) & ~terminated
        goal = cfg.reward.goal_bonus * success.float()
        reward = R.total_reward(imitation, success, schedule.w_imi, schedule.w_goal, cfg.reward.goal_bonus)
        terms |= {"imitation": imitation, "goal": goal}
        final_obs = self.observe()
        obs = final_obs
        done = terminated | truncated
        if done.any():
            ids = torch.nonzero(done).flatten()
            self.reset(ids, schedule)
            obs = final_obs.clone()
            rows = self.backend.tensors.rows(ids)
            if self.obs_noise is not None:
                rows = self.obs_noise.apply(rows, self.steps[ids], ids)
            obs[ids] = self.obs(rows, self.frame[ids])  # the new episodes only
        stored = executed if cfg.shadow.stored_action == "executed" else policy
        return StepResult(
            obs, reward, terminated, truncated, success, final_obs, stored, expert, terms, pe, oe, diverged, failures
        )

    @staticmethod
    def _spec_friction(task: Task) -> np.ndarray:
        """The object geoms' friction (G, 3) as built (the spec's: the model's may carry a curriculum)."""
        spec = task.scene.spec
        return np.array([spec.geom(task.scene.model.geom(int(g)).name).friction for g in task.scene.object_geoms])

    def _physics_curricula(self, schedule: Schedule) -> None:
        """ManipTrans's curricula on the object: gravity scaled by `schedule.gravity` (the rest of its
        weight carried by an upward force at its centre of mass) and friction by `schedule.friction`
        (`Backend.set_geom_friction`: every env of the task; the CPU backend changes the scene's model
        in place, so an evaluation env on the same scene sets it back to 1 on its next step)."""
        if not self.has_object:
            return
        lift = (1.0 - schedule.gravity) * self.object_weight
        if lift != self.lift_now:
            wrench = torch.zeros((self.n, 6))
            wrench[:, 2] = lift
            self.backend.set_object_wrench(wrench)
            self.lift_now = lift
        if self.friction0 is not None:
            want = self.friction0 * schedule.friction
            if not np.array_equal(self.backend.geom_friction(self.object_geoms), want):
                self.backend.set_geom_friction(self.object_geoms, want)

    def _failures(self, pe: Tensor, oe: Tensor, schedule: Schedule) -> dict[str, Tensor]:
        """Each failure criterion (N,) bool at this step; the episode fails where any holds."""
        if not schedule.training:
            return {"evaluation": T.evaluation_failure(pe, oe)}
        cfg, sim, f = self.cfg.termination, self.backend.tensors, self.frame
        out = {"object": T.object_deviation(pe, oe, schedule.scale, cfg)} if self.has_object else {}
        tips = torch.zeros(self.n, dtype=torch.bool)
        unintended = torch.zeros(self.n, dtype=torch.bool)
        n_contact = torch.zeros(self.n, dtype=torch.long)
        n_expert = torch.zeros(self.n, dtype=torch.long)
        for side, h in sim.hands.items():
            eh = self.e.hands[side]
            touching = h.fingertip_contacts > 0
            n_contact += h.contact_regions() if cfg.contact_count == "regions" else h.object_contacts.long()
            n_expert += eh.contacts[f].sum(-1)
            if schedule.strict:
                tip_err = (h.fingertip_pos - eh.fingertips[f]).norm(dim=-1)
                near = eh.tip_distance[f] < cfg.tip_check_near
                tips |= T.fingertip_deviation(tip_err, self.roles[side], schedule.scale, cfg, near)
                unintended |= T.unintended_contact(touching, self.expert_touch[side][f])
        if schedule.strict:
            out["fingertip"] = tips
            if self.has_object:
                out["unintended_contact"] = unintended
        started = self.steps >= cfg.t_min
        if not schedule.strict and self.has_object:
            few = T.too_few_contacts(n_contact, n_expert, self.n_min) & started & self.grasp_needed[f]
            out["too_few_contacts"] = self._recount_near(sim, few, n_expert)
        return {k: v & started for k, v in out.items()} | {"runaway": self._runaway(sim)}

    def _recount_near(self, sim: SimTensors, few: Tensor, n_expert: Tensor) -> Tensor:
        """`few` (N,) (too few contact regions touching) with the envs rechecked where fingers whose
        fingertip link is within `contact_near` of the object count too. Only those envs: for all 64
        envs of the Inspire task the query took 0.2x the step's physics (both timed on a loaded
        machine)."""
        d = self.cfg.termination.contact_near
        if d <= 0 or self.cfg.termination.contact_count != "regions" or self.task.shape is None or not bool(few.any()):
            return few
        if self._proximity is None:
            self._proximity = TipProximity(self.task.scene, self.task.shape)
        idx = torch.nonzero(few, as_tuple=True)[0]
        sub = sim.rows(idx)
        near = self._proximity.near(sub, d)
        n = sum(h.contact_regions(near[side]) for side, h in sub.hands.items())
        few = few.clone()
        few[idx] = T.too_few_contacts(torch.as_tensor(n), n_expert[idx], self.n_min)
        return few

    def _runaway(self, sim) -> Tensor:
        c = self.cfg.termination
        bad = (sim.obj_linvel.norm(dim=-1) > c.max_obj_speed) | (sim.obj_angvel.norm(dim=-1) > c.max_obj_ang_speed)
        for h in sim.hands.values():
            bad |= h.wrist_linvel.norm(dim=-1) > c.max_wrist_speed
            bad |= h.wrist_angvel.norm(dim=-1) > c.max_wrist_ang_speed
            if h.joint_vel.shape[1]:
                bad |= h.joint_vel.abs().mean(-1) > c.max_joint_speed
        return bad


def _cat_dicts(parts: list[dict[str, Tensor]], sizes: list[int], dtype: torch.dtype) -> dict[str, Tensor]:
    """Concatenate per-group dicts of (n_g,) tensors; a key a group lacks is zeros there."""
    keys = sorted(set().union(*parts))
    return {
        k: torch.cat([p.get(k, torch.zeros(n, dtype=dtype)) for p, n in zip(parts, sizes, strict=True)]) for k in keys
    }


def first_episodes(
    env: TaskVecEnv, act: Callable[[TaskVecEnv], Tensor] | None = None, max_steps: int | None = None,
    failures: dict[str, int] | None = None, on_step: Callable[[StepResult, Tensor], None] | None = None,
) -> tuple[Tensor, Tensor, Tensor]:  # fmt: skip
    """Step until every env's current episode has ended (or `max_steps`), with actions `act(env)`
    (N, A) (default: zero actions); the (N,) success and ended masks and lengths [steps] of those
    episodes (later episodes of an env are ignored). With `failures`, each failure criterion's name
    is counted there once per episode it ended (several may end one). `on_step(step_result, alive)`
    sees each step, `alive` (N,) the envs whose first episode it still belongs to."""
    n = env.num_envs
    alive, success = torch.ones(n, dtype=torch.bool), torch.zeros(n, dtype=torch.bool)
    length = torch.zeros(n, dtype=torch.long)
    steps = 0
    while alive.any() and (max_steps is None or steps < max_steps):
        out = env.step(torch.zeros(n, env.action_size) if act is None else act(env))
        if failures is not None:
            for k, v in out.failures.items():
                failures[k] = failures.get(k, 0) + int((v & alive & out.terminated).sum())
        if on_step is not None:
            on_step(out, alive)
        success |= out.success & alive
        length += alive.long()
        alive &= ~out.done
        steps += 1
    return success, ~alive, length


class TaskVecEnv:
    """N envs over `tasks` (`num_envs[i]` envs of task i, or the same number each); see the module
    docstring. The schedule (`beta`, reward weights, `S`, failure phase) is set by the trainer each
    epoch (`schedule = curriculum.schedule()`), `Schedule.evaluation()` for evaluation."""

    def __init__(
        self,
        tasks: Sequence[Task],
        num_envs: int | Sequence[int],
        cfg: EnvConfig = EnvConfig(),
        sim: SimName = "cpu",
        nthread: int | None = None,
    ) -> None:
        if not tasks:
            raise ValueError("a vector env needs at least one task")
        counts = [num_envs] * len(tasks) if isinstance(num_envs, int) else list(num_envs)
        if len(counts) != len(tasks) or min(counts) < 1:
            raise ValueError(f"num_envs must be >= 1 per task; got {counts} for {len(tasks)} task(s)")
        self.cfg = cfg
        self.gen = torch.Generator().manual_seed(cfg.seed)
        self.groups = [_Group(t, n, cfg, sim, nthread, self.gen) for t, n in zip(tasks, counts, strict=True)]
        self.num_envs = sum(counts)
        self.layout: ObsLayout = self.groups[0].obs.layout
        self.obs_size = self.layout.size
        self.action_size = self.groups[0].actions.size
        self.schedule: Schedule = Curriculum().schedule()
        self.task_index = torch.cat([torch.full((g.n,), i) for i, g in enumerate(self.groups)])

    @property
    def action_mask(self) -> Tensor:
        """(N, A) bool: the action dimensions that drive a real actuator in each env."""
        return torch.cat([g.actions.mask.expand(g.n, -1) for g in self.groups])

    @property
    def frame(self) -> Tensor:
        """(N,) the trajectory frame each env is at."""
        return torch.cat([g.frame for g in self.groups])

    @property
    def diverged_count(self) -> int:
        """Simulation divergences (env resets by the backend) since construction."""
        return sum(g.backend.diverged_count for g in self.groups)

    def reset(self) -> Tensor:
        """Start new episodes in every env; (N, O) observations."""
        for g in self.groups:
            g.reset(torch.arange(g.n), self.schedule)
        return torch.cat([g.observe() for g in self.groups])

    def reset_at(self, frames: Tensor, states: Tensor | None = None) -> Tensor:
        """Start every env at the given trajectory frames (N,) (clamped to each task's last start),
        in the expert's state there or in the given full-physics `states` (N, nstate)."""
        out, i = [], 0
        for g in self.groups:
            fr = frames[i : i + g.n].long().clamp(0, g.t_max - 2)
            g.backend.reset(torch.arange(g.n), g.e.states[fr] if states is None else states[i : i + g.n])
            g.frame, g.steps = fr.clone(), torch.zeros(g.n, dtype=torch.long)
            out.append(g.observe())
            i += g.n
        return torch.cat(out)

    def expert_action(self) -> Tensor:
        """`Δa^E` (N, A) at the envs' current frames."""
        return torch.cat([g.expert_action() for g in self.groups])

    def step(self, action: Tensor) -> StepResult:
        """Advance every env by one control step with actions (N, A)."""
        if action.shape != (self.num_envs, self.action_size):
            raise ValueError(f"actions must be ({self.num_envs}, {self.action_size}), got {tuple(action.shape)}")
        if not torch.isfinite(action).all():
            raise ValueError("the actions contain NaN or infinite values")
        action = action.detach().to(torch.float32).cpu()
        parts, i = [], 0
        for g in self.groups:
            parts.append(g.step(action[i : i + g.n], self.schedule))
            i += g.n
        if len(parts) == 1:
            return parts[0]
        sizes = [g.n for g in self.groups]
        terms = _cat_dicts([p.terms for p in parts], sizes, torch.float32)
        failures = _cat_dicts([p.failures for p in parts], sizes, torch.bool)
        cat = {
            f.name: torch.cat([getattr(p, f.name) for p in parts])
            for f in dataclasses.fields(StepResult)
            if f.name not in ("terms", "failures")
        }
        return StepResult(**cat, terms=terms, failures=failures)

    def close(self) -> None:
        for g in self.groups:
            close = getattr(g.backend, "close", None)
            if close is not None:
                close()
