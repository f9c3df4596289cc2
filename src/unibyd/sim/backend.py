"""The batched-simulation interface the task code sees, and `make_backend` to pick one (`cpu` | `warp`).

A backend holds N copies (envs) of one compiled scene. Per control step the caller sets actuator
targets and an external wrench on the object, calls `step()` (which runs `substeps` physics steps),
and reads `tensors`. Timing of the tensors: they are one consistent snapshot, taken at the start of
the control step's last physics substep (MuJoCo computes sensors before it integrates), i.e. one
physics timestep before the state `get_state()` returns; after `reset` they describe the reset state.

Object support (the shadow engine's PD, `sim.support`): `set_object_support(target, beta)` makes the
backend add the support wrench, evaluated from the state at every physics substep, to the external
wrench; `beta = 0` for every env switches it off (and costs nothing).

Divergence: after each step an env whose state is not finite, whose speed exceeds `max_qvel`, or that
MuJoCo itself reset (its clock went back) is reset to the state it was last reset to; `step()` returns
the mask of such envs (the task ends their episodes) and `diverged_count` counts them all.
"""

from __future__ import annotations

import abc
from typing import Literal

import numpy as np
import torch

from unibyd.errors import UniBYDError
from unibyd.sim.scene import Scene
from unibyd.sim.state import StateLayout
from unibyd.sim.support import ObjectSupport, ObjectTarget, SupportConfig
from unibyd.sim.tensors import SimTensors, TensorLayout

SimName = Literal["cpu", "warp"]
MAX_QVEL = 1e3
"""Default speed [m/s or rad/s, any dof] beyond which an env counts as diverged."""


class SimError(UniBYDError, RuntimeError):
    """A backend cannot be made or used as asked."""


class Backend(abc.ABC):
    """N envs of one scene. Arrays are (N, ...) torch tensors; states are float64, the rest float32."""

    def __init__(
        self, scene: Scene, num_envs: int, max_qvel: float = MAX_QVEL, support: SupportConfig = SupportConfig()
    ) -> None:
        if scene.physics is None:
            raise SimError("the scene has no PhysicsConfig: build it with build_scene(..., physics=PhysicsConfig())")
        if num_envs < 1:
            raise SimError(f"num_envs must be >= 1, got {num_envs}")
        self.scene = scene
        self.num_envs = num_envs
        self.substeps = scene.physics.substeps
        self.dt = scene.physics.timestep * self.substeps
        self.max_qvel = max_qvel
        self.state_layout = StateLayout.of(scene.model)
        self.tensor_layout = TensorLayout.of(scene)
        self.diverged_count = 0
        self.support = ObjectSupport(scene, support) if scene.object_qpos >= 0 else None
        self._target: ObjectTarget | None = None
        self._beta = torch.zeros(num_envs, dtype=torch.float64)

    def set_object_support(self, target: ObjectTarget, beta: torch.Tensor | float) -> None:
        """Pull the object towards `target` ((N, ...) tensors) with the support's share `beta`
        (scalar or (N,) in [0, 1]) during the following steps; `beta = 0` switches it off."""
        if self.support is None:
            raise SimError("the scene has no object to support")
        self._target = target.to(dtype=torch.float64)
        self._beta = torch.as_tensor(beta, dtype=torch.float64).expand(self.num_envs).clone()

    def _support_active(self) -> bool:
        return self._target is not None and bool((self._beta > 0).any())

    def _support_wrench(self, state: torch.Tensor) -> torch.Tensor:
        """(N, 6 `support.bodies`) support wrench from full-physics states (N, nstate) float64."""
        assert self.support is not None and self._target is not None
        return self.support.wrench(state, self._target, self._beta)

    @abc.abstractmethod
    def geom_friction(self, geoms: np.ndarray) -> np.ndarray:
        """(K, 3) sliding, torsional and rolling friction of geoms `geoms` (K,) as simulated now."""

    @abc.abstractmethod
    def set_geom_friction(self, geoms: np.ndarray, friction: np.ndarray) -> None:
        """Simulate geoms `geoms` (K,) with `friction` (K, 3) in every env from the next step on (a
        friction curriculum)."""

    @property
    def nu(self) -> int:
        return int(self.scene.model.nu)

    @property
    @abc.abstractmethod
    def tensors(self) -> SimTensors:
        """The task tensors of all envs (views, refreshed in place by `step` and `reset`)."""

    @abc.abstractmethod
    def reset(self, env_ids: torch.Tensor | np.ndarray, states: torch.Tensor | np.ndarray) -> None:
        """Set envs `env_ids` (K,) to full-physics `states` (K, nstate); they become those envs' reset
        states (used again if they diverge)."""

    @abc.abstractmethod
    def get_state(self) -> torch.Tensor:
        """Exact full-physics states of all envs (N, nstate) float64 (a copy)."""

    @abc.abstractmethod
    def set_ctrl(self, ctrl: torch.Tensor | np.ndarray) -> None:
        """Actuator targets (N, nu) held during the next step (clamped to the control ranges by MuJoCo)."""

    @abc.abstractmethod
    def set_object_wrench(self, wrench: torch.Tensor | np.ndarray) -> None:
        """External force [N] and torque [N m] (N, 6) on the object, world frame, at its centre of mass,
        held during the next step and kept until set again."""

    @abc.abstractmethod
    def step(self) -> torch.Tensor:
        """Advance every env by one control step; returns the (N,) bool mask of envs that diverged and
        were reset."""


def make_backend(
    scene: Scene,
    num_envs: int,
    sim: SimName = "cpu",
    *,
    nthread: int | None = None,
    max_qvel: float = MAX_QVEL,
    support: SupportConfig = SupportConfig(),
) -> Backend:
    """A backend of `num_envs` copies of `scene`: `cpu` (native MuJoCo on `nthread` threads, default
    all cores) or `warp` (MuJoCo Warp, on a GPU when there is one; the `warp` extra)."""
    if sim == "cpu":
        from unibyd.sim.cpu import CpuBackend

        return CpuBackend(scene, num_envs, nthread=nthread, max_qvel=max_qvel, support=support)
    if sim == "warp":
        from unibyd.sim.warp import WarpBackend  # raises SimError naming the extra when Warp is missing

        return WarpBackend(scene, num_envs, max_qvel=max_qvel, support=support)
    raise SimError(f"unknown backend {sim!r}; known: cpu, warp")
