"""CPU backend: native MuJoCo, every env stepped by `mujoco.rollout` on a persistent thread pool.

Envs live as full-physics state vectors (N, nstate) rather than one `MjData` each: per control step,
one `rollout` call (C++, GIL released, `nthread` workers, one `MjData` per worker) runs `substeps`
physics steps of every env with the held controls and object wrench, writing states and sensordata
into preallocated arrays; the task tensors are then two vectorised gathers. No Python runs per env.
Every control step starts from a zero solver warm-start, which makes a state vector the whole truth
(exact save/restore; batched stepping equals stepping an env alone).
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
import torch
from mujoco import rollout

from unibyd.sim.backend import MAX_QVEL, Backend
from unibyd.sim.scene import Scene
from unibyd.sim.state import default_state
from unibyd.sim.support import SupportConfig
from unibyd.sim.support_numpy import object_wrench_numpy
from unibyd.sim.tensors import SimTensors

_CONTROL = int(mujoco.mjtState.mjSTATE_CTRL) | int(mujoco.mjtState.mjSTATE_XFRC_APPLIED)


def _numpy(x: torch.Tensor | np.ndarray) -> np.ndarray:
    return x.detach().cpu().numpy() if isinstance(x, torch.Tensor) else np.asarray(x)


class CpuBackend(Backend):
    """`num_envs` envs of `scene` on `nthread` threads (default: the CPU cores this process may use)."""

    def __init__(
        self,
        scene: Scene,
        num_envs: int,
        nthread: int | None = None,
        max_qvel: float = MAX_QVEL,
        support: SupportConfig = SupportConfig(),
    ) -> None:
        super().__init__(scene, num_envs, max_qvel, support)
        model = scene.model
        n, k = num_envs, self.substeps
        self.nthread = max(1, nthread if nthread is not None else len(os.sched_getaffinity(0)))
        self._pool = rollout.Rollout(nthread=self.nthread if self.nthread > 1 else 0)
        self._datas = [mujoco.MjData(model) for _ in range(self.nthread)]
        self._models = [model] * n
        nstate = self.state_layout.nstate
        self._state = np.tile(default_state(model), (n, 1))
        self._reset_state = self._state.copy()
        ncontrol = mujoco.mj_stateSize(model, _CONTROL)
        self._control = np.zeros((n, k, ncontrol))
        self._ctrl = self._control[:, :, : model.nu]
        body = scene.object_body
        self._wrench = self._control[:, :, model.nu + 6 * body : model.nu + 6 * body + 6] if body >= 0 else None
        # an articulated object's moving part (the next body), which only the support pushes
        parts = self.support.bodies if self.support is not None else 1
        self._part = self._control[:, :, model.nu + 6 * body + 6 : model.nu + 6 * body + 12] if parts > 1 else None
        self._external = np.zeros((n, 6))  # the wrench set by the caller (the support is added to it)
        self._one_state, self._one_sens = np.zeros((n, 1, nstate)), np.zeros((n, 1, model.nsensordata))
        self._out_state = np.zeros((n, k, nstate))
        self._out_sens = np.zeros((n, k, model.nsensordata))
        lay = self.tensor_layout
        self._ks = len(lay.state_src)
        self._buffer = torch.zeros((n, lay.width), dtype=torch.float32)
        self._buf_np = self._buffer.numpy()
        self._tensors = lay.views(self._buffer, scene)
        self._qvel = self.state_layout.qvel
        self.reset(np.arange(n), self._state)

    @property
    def tensors(self) -> SimTensors:
        return self._tensors

    def _run(self, env: np.ndarray | None, nstep: int) -> None:
        """Roll envs (`None` = all) out for `nstep` (1 or `substeps`) physics steps from their states."""
        if env is None:
            state, control, out_s, out_d, models = (
                self._state,
                self._control,
                self._out_state,
                self._out_sens,
                self._models,
            )
        else:
            state, control = self._state[env], np.ascontiguousarray(self._control[env, :nstep])
            out_s, out_d = self._out_state[env, :nstep].copy(), self._out_sens[env, :nstep].copy()
            models = self._models[: len(env)]
        self._pool.rollout(
            models, self._datas, state, control, control_spec=_CONTROL, skip_checks=True, nstep=nstep,
            state=out_s, sensordata=out_d, chunk_size=max(1, len(models) // (4 * self.nthread)),
        )  # fmt: skip
        if env is not None:
            self._out_state[env, :nstep], self._out_sens[env, :nstep] = out_s, out_d

    def _gather(self, env: np.ndarray | None, snapshot: np.ndarray, sensors: np.ndarray) -> None:
        """Fill the tensor buffer rows `env` (None = all) from snapshot states and sensordata."""
        rows = slice(None) if env is None else env
        lay = self.tensor_layout
        self._buf_np[rows, : self._ks] = snapshot[:, lay.state_src]
        self._buf_np[rows, self._ks :] = sensors[:, lay.sensor_src]

    def reset(self, env_ids: torch.Tensor | np.ndarray, states: torch.Tensor | np.ndarray) -> None:
        env = _numpy(env_ids).astype(np.int64).ravel()
        st = np.asarray(_numpy(states), dtype=np.float64).reshape(len(env), -1)
        if st.shape[1] != self.state_layout.nstate:
            raise ValueError(f"states must be (K, {self.state_layout.nstate}), got {st.shape}")
        self._state[env] = st
        self._reset_state[env] = st
        # one physics step of the reset envs computes their sensors at the reset state (the step is
        # discarded; actuator forces read the envs' current targets)
        self._run(env, 1)
        self._gather(env, st, self._out_sens[env, 0])

    def geom_friction(self, geoms: np.ndarray) -> np.ndarray:
        return self.scene.model.geom_friction[geoms].copy()

    def set_geom_friction(self, geoms: np.ndarray, friction: np.ndarray) -> None:
        self.scene.model.geom_friction[geoms] = friction  # every env steps this model

    def get_state(self) -> torch.Tensor:
        return torch.from_numpy(self._state.copy())

    def set_ctrl(self, ctrl: torch.Tensor | np.ndarray) -> None:
        self._ctrl[:] = _numpy(ctrl)[:, None, :]

    def set_object_wrench(self, wrench: torch.Tensor | np.ndarray) -> None:
        if self._wrench is None:
            raise ValueError("the scene has no object to push")
        self._external[:] = _numpy(wrench)
        self._wrench[:] = self._external[:, None, :]

    def _run_supported(self) -> None:
        """The substeps one at a time, the support wrench recomputed from the state before each."""
        assert self._wrench is not None
        state = self._state
        for k in range(self.substeps):
            wrench = self._support_wrench_numpy(state)
            self._wrench[:, 0] = self._external + wrench[:, :6]
            if self._part is not None:
                self._part[:, 0] = wrench[:, 6:]
            self._pool.rollout(
                self._models, self._datas, state, self._control[:, :1].copy(), control_spec=_CONTROL,
                skip_checks=True, nstep=1, state=self._one_state, sensordata=self._one_sens,
                chunk_size=max(1, len(self._models) // (4 * self.nthread)),
            )  # fmt: skip
            self._out_state[:, k], self._out_sens[:, k] = self._one_state[:, 0], self._one_sens[:, 0]
            state = self._out_state[:, k].copy()
        self._wrench[:] = self._external[:, None, :]
        if self._part is not None:
            self._part[:] = 0.0

    def _support_wrench_numpy(self, state: np.ndarray) -> np.ndarray:
        """`_support_wrench` in numpy (`sim.support_numpy`: the same formula, a fraction of the cost)."""
        assert self.support is not None and self._target is not None
        return object_wrench_numpy(self.support, state, self._target, self._beta)

    def step(self) -> torch.Tensor:
        t0 = self._state[:, 0].copy()
        if self._support_active():
            self._run_supported()
        else:
            self._run(None, self.substeps)
        last = self._out_state[:, -1]
        snapshot = self._out_state[:, -2] if self.substeps > 1 else self._state
        self._gather(None, snapshot, self._out_sens[:, -1])
        self._state[:] = last
        bad = ~np.isfinite(last).all(axis=1)
        bad |= np.abs(np.nan_to_num(last[:, self._qvel], nan=np.inf)).max(axis=1) > self.max_qvel
        bad |= last[:, 0] < t0 + 0.5 * self.dt  # MuJoCo reset the env itself (or stopped on a warning)
        if bad.any():
            env = np.flatnonzero(bad)
            self.diverged_count += len(env)
            self.reset(env, self._reset_state[env])
        return torch.from_numpy(bad)

    def close(self) -> None:
        self._pool.close()

    def __del__(self) -> None:
        pool = getattr(self, "_pool", None)
        if pool is not None and pool.rollout_ is not None:
            pool.close()
