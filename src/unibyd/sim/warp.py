"""MuJoCo Warp backend: every env one world of one `mujoco_warp` batch (`nworld = num_envs`), on a GPU
(or, slowly, on the CPU: Warp compiles its kernels for the host too, which is what the parity tests
run on). The `warp` extra: `pip install 'unibyd[warp]'` (warp-lang, mujoco-warp).

Same contract as the CPU backend (`sim.backend`): full-physics states (N, nstate) in and out, actuator
targets and an object wrench held for a control step of `substeps` physics steps, the task tensors as
one snapshot taken at the start of the last substep (the state before it, the sensors MuJoCo computes
in it), every control step started from a zero solver warm-start, diverged envs reset to their last
reset state, the shadow engine's object support recomputed before every substep (on the Warp device).

Torch and Warp share memory: `ctrl`, `xfrc_applied`, the state arrays and `sensordata` are Warp
arrays seen as torch tensors (`wp.to_torch`, no copies), on the Warp device. The task tensors are
gathered into a torch buffer on the same device; the task code above the backend runs on the CPU, so
on a GPU those gathered columns (N x ~200 floats) are copied to the host once per control step.
Warp computes in float32: states come back as float64 tensors holding float32 values, so a Warp
trajectory matches a CPU one to float32 rounding and solver differences (`tests/sim/test_warp.py`
states the tolerances), not bit for bit.

MuJoCo Warp holds contacts and constraint rows in buffers sized when the worlds are made (`nconmax`,
`njmax` per world; by default its guess from the model) and drops what does not fit, flagging the world
in `Data.overflow`. The backend reads those flags after every call: where contacts or rows were
dropped it doubles the buffers that overflowed, warns, and reruns the control step from the state it
started in, so a grasp tighter than the guess gives the same physics, not a silently wrong one. A world
whose accelerations MuJoCo Warp flags as bad (NaN, Inf, > 1e10) is reset like a diverged one.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import mujoco
import numpy as np
import torch

from unibyd.sim.backend import MAX_QVEL, Backend, SimError
from unibyd.sim.scene import Scene
from unibyd.sim.state import FULLPHYSICS, default_state
from unibyd.sim.support import ObjectTarget, SupportConfig
from unibyd.sim.tensors import SimTensors

_FIELDS = {  # full-physics state components -> Warp `Data` fields
    int(mujoco.mjtState.mjSTATE_TIME): "time",
    int(mujoco.mjtState.mjSTATE_QPOS): "qpos",
    int(mujoco.mjtState.mjSTATE_QVEL): "qvel",
    int(mujoco.mjtState.mjSTATE_ACT): "act",
    int(mujoco.mjtState.mjSTATE_HISTORY): "history",
}
GROWTH_LIMIT = 6
"""Doublings of the contact / constraint buffers one call may make before the backend gives up."""


def _modules():
    try:
        import mujoco_warp
        import warp
    except ImportError:
        raise SimError(
            "the warp backend needs MuJoCo Warp: pip install 'unibyd[warp]' (warp-lang, mujoco-warp)"
        ) from None
    return warp, mujoco_warp


def state_components(model: mujoco.MjModel) -> list[tuple[str, slice]]:
    """The Warp field and the slice of a full-physics state vector of each non-empty component, in the
    vector's order; `SimError` for a component Warp does not hold (plugin, plasticity state)."""
    out, start = [], 0
    bit = 1
    while bit <= FULLPHYSICS:
        if FULLPHYSICS & bit:
            size = mujoco.mj_stateSize(model, bit)
            if size:
                if bit not in _FIELDS:
                    raise SimError(f"the warp backend cannot hold state component {mujoco.mjtState(bit).name}")
                out.append((_FIELDS[bit], slice(start, start + size)))
                start += size
        bit <<= 1
    return out


class WarpBackend(Backend):
    """`num_envs` worlds of `scene` in MuJoCo Warp on `device` (default: Warp's preferred device, a GPU
    when there is one)."""

    def __init__(
        self,
        scene: Scene,
        num_envs: int,
        max_qvel: float = MAX_QVEL,
        support: SupportConfig = SupportConfig(),
        device: str | None = None,
        nconmax: int | None = None,
        njmax: int | None = None,
    ) -> None:
        super().__init__(scene, num_envs, max_qvel, support)
        wp, mjw = _modules()
        self.wp, self.mjw = wp, mjw
        self.device = wp.get_device(device) if device else wp.get_preferred_device()
        model = scene.model
        self.components = state_components(model)
        self._host = mujoco.MjData(model)  # no contacts yet: they need no room before the first reset
        with wp.ScopedDevice(self.device):
            self.m = mjw.put_model(model)
        self._friction = model.geom_friction.copy()  # (ngeom, 3) as this copy simulates it
        self.torch_device = wp.device_to_torch(self.device)
        flag = mjw.OverflowType
        self._lost_contacts = int(flag.BROADPHASE | flag.NARROWPHASE | flag.CCD)
        self._lost_rows = int(flag.NEFC | flag.NJMAX_NNZ)
        self._bad_qacc = int(flag.BADQACC)
        self._allocate(nconmax, njmax)
        self._on_device: tuple[ObjectTarget, torch.Tensor] | None = None  # the support's target and beta
        self._body = scene.object_body
        self._external = torch.zeros((num_envs, 6), dtype=torch.float32, device=self.torch_device)
        lay = self.tensor_layout
        self._state_src = torch.as_tensor(lay.state_src, device=self.torch_device)
        self._sensor_src = torch.as_tensor(lay.sensor_src, device=self.torch_device)
        self._gathered = torch.zeros((num_envs, lay.width), dtype=torch.float32, device=self.torch_device)
        # the task code runs on the CPU: on a GPU the gathered columns are copied to the host once per step
        self._buffer = (
            self._gathered if self._gathered.device.type == "cpu" else torch.zeros_like(self._gathered, device="cpu")
        )
        self._tensors = lay.views(self._buffer, scene)
        self._reset_state = torch.as_tensor(np.tile(default_state(model), (num_envs, 1)), device=self.torch_device)
        self.reset(torch.arange(num_envs), self._reset_state.clone())

    def _allocate(self, nconmax: int | None, njmax: int | None, state: torch.Tensor | None = None) -> None:
        """(Re)build the Warp `Data` of all worlds with room for `nconmax` contacts and `njmax`
        constraint rows per world (None: MuJoCo Warp's guess from the model), and the torch views of
        it; a rebuild takes `state` (N, nstate), the controls and the object wrench of the one it
        replaces."""
        wp = self.wp
        ctrl = self._ctrl.clone() if state is not None else None
        with wp.ScopedDevice(self.device):
            self.d = self.mjw.put_data(self.scene.model, self._host, nworld=self.num_envs, nconmax=nconmax, njmax=njmax)
        self.nconmax, self.njmax = int(self.d.naconmax) // self.num_envs, int(self.d.njmax)
        t = lambda name: wp.to_torch(getattr(self.d, name))
        self._views = {name: t(name) for name, _ in self.components}
        self._ctrl, self._warm, self._sens = t("ctrl"), t("qacc_warmstart"), t("sensordata")
        self._xfrc = t("xfrc_applied")  # (N, nbody, 6): force, torque
        self._overflow = t("overflow")  # (N,) OverflowType bits, sticky until zeroed
        if state is not None and ctrl is not None:
            self._write_state(torch.arange(self.num_envs, device=self.torch_device), state)
            self._ctrl.copy_(ctrl)
            if self._body >= 0:
                self._xfrc[:, self._body] = self._external

    def _with_room(self, advance: Callable[[], None]) -> torch.Tensor:
        """Run `advance` (MuJoCo Warp calls on every world). Where a world's contacts or constraint rows
        overflowed their buffers, MuJoCo Warp has dropped some and its result is wrong: double the
        buffers that overflowed and run `advance` again from the same state, up to `GROWTH_LIMIT` times.
        Returns the (N,) overflow bits of the run that fitted."""
        start = self._full_state()
        for _ in range(GROWTH_LIMIT + 1):
            self._overflow.zero_()
            advance()
            flags = self._overflow.clone()
            lost = flags & (self._lost_contacts | self._lost_rows)
            if not bool(lost.any()):  # the one host sync of the common case
                return flags
            contacts, rows = bool((lost & self._lost_contacts).any()), bool((lost & self._lost_rows).any())
            worlds = int((lost != 0).sum())
            nconmax, njmax = self.nconmax * (2 if contacts else 1), self.njmax * (2 if rows else 1)
            what = " and ".join(name for name, hit in (("contacts", contacts), ("constraint rows", rows)) if hit)
            warnings.warn(
                f"warp backend: {what} overflowed in {worlds} of {self.num_envs} worlds "
                f"(nconmax {self.nconmax}, njmax {self.njmax} per world); rerunning with nconmax {nconmax}, "
                f"njmax {njmax} (WarpBackend(..., nconmax=, njmax=) starts there)",
                stacklevel=3,
            )
            self._allocate(nconmax, njmax, start)
        raise SimError(
            f"warp backend: contacts or constraint rows still overflow at nconmax {self.nconmax}, njmax "
            f"{self.njmax} per world after {GROWTH_LIMIT} doublings; the scene is probably diverging"
        )

    @property
    def tensors(self) -> SimTensors:
        return self._tensors

    def _full_state(self) -> torch.Tensor:
        """(N, nstate) float64 from the Warp arrays."""
        parts = [self._views[name].reshape(self.num_envs, -1).double() for name, _ in self.components]
        return torch.cat(parts, 1)

    def _write_state(self, env: torch.Tensor, states: torch.Tensor) -> None:
        for name, sl in self.components:
            view = self._views[name]
            value = states[:, sl].to(view.dtype)
            view[env] = value.reshape(view[env].shape)

    def _gather_state(self, rows: torch.Tensor | slice, state: torch.Tensor) -> None:
        self._gathered[rows, : len(self._state_src)] = state[:, self._state_src].float()

    def _gather_sensors(self, rows: torch.Tensor | slice) -> None:
        self._gathered[rows, len(self._state_src) :] = self._sens[rows][:, self._sensor_src]
        if self._buffer is not self._gathered:
            cpu_rows = rows.cpu() if isinstance(rows, torch.Tensor) else rows
            self._buffer[cpu_rows] = self._gathered[rows].cpu()

    def reset(self, env_ids: torch.Tensor | np.ndarray, states: torch.Tensor | np.ndarray) -> None:
        # torch.as_tensor, not np.asarray: `step` resets diverged envs with tensors on the Warp device
        env = torch.as_tensor(env_ids, dtype=torch.long, device=self.torch_device).ravel()
        st = torch.as_tensor(states, dtype=torch.float64, device=self.torch_device).reshape(len(env), -1)
        if st.shape[1] != self.state_layout.nstate:
            raise ValueError(f"states must be (K, {self.state_layout.nstate}), got {tuple(st.shape)}")
        self._reset_state[env] = st
        self._write_state(env, st)
        # the reset envs' sensors at their reset state: one forward pass (it changes no state)
        with self.wp.ScopedDevice(self.device):
            self._with_room(lambda: self.mjw.forward(self.m, self.d))
        self._gather_state(env, st)
        self._gather_sensors(env)

    def set_object_support(self, target: ObjectTarget, beta: torch.Tensor | float) -> None:
        super().set_object_support(target, beta)
        assert self._target is not None
        moved = self._target.to(device=self.torch_device)
        self._on_device = (moved, self._beta.to(self.torch_device))

    def geom_friction(self, geoms: np.ndarray) -> np.ndarray:
        return self._friction[geoms].copy()

    def set_geom_friction(self, geoms: np.ndarray, friction: np.ndarray) -> None:
        """In this backend's copy of the model (`scene.model` keeps its values); every world shares it."""
        self._friction[geoms] = friction
        view = self.wp.to_torch(self.m.geom_friction)  # (1, ngeom, 3): one row for every world
        ids = torch.as_tensor(np.asarray(geoms), dtype=torch.long, device=view.device)
        view[:, ids] = torch.as_tensor(np.asarray(friction), dtype=view.dtype, device=view.device)

    def get_state(self) -> torch.Tensor:
        return self._full_state().cpu()

    def set_ctrl(self, ctrl: torch.Tensor | np.ndarray) -> None:
        self._ctrl.copy_(ctrl if isinstance(ctrl, torch.Tensor) else torch.as_tensor(np.asarray(ctrl)))

    def set_object_wrench(self, wrench: torch.Tensor | np.ndarray) -> None:
        if self._body < 0:
            raise ValueError("the scene has no object to push")
        w = wrench if isinstance(wrench, torch.Tensor) else torch.as_tensor(np.asarray(wrench))
        self._external.copy_(w)
        self._xfrc[:, self._body] = self._external

    def step(self) -> torch.Tensor:
        t0 = self._views["time"].clone()
        self._warm.zero_()
        supported = self._support_active()

        def advance() -> None:
            for k in range(self.substeps):
                if supported:  # on the Warp device: no host round trip per substep
                    assert self.support is not None and self._on_device is not None
                    wrench = self.support.wrench(self._full_state(), *self._on_device).float()
                    self._xfrc[:, self._body] = self._external + wrench[:, :6]
                    if wrench.shape[1] > 6:  # an articulated object's moving part: the next body
                        self._xfrc[:, self._body + 1] = wrench[:, 6:]
                if k == self.substeps - 1:
                    self._gather_state(slice(None), self._full_state())
                self.mjw.step(self.m, self.d)

        with self.wp.ScopedDevice(self.device):
            flags = self._with_room(advance)
        if supported:
            self._xfrc[:, self._body] = self._external
            if self.support is not None and self.support.bodies > 1:
                self._xfrc[:, self._body + 1] = 0.0
        self._gather_sensors(slice(None))
        last = self._full_state()
        qvel = last[:, self.state_layout.qvel]
        bad = ~torch.isfinite(last).all(1) | ((flags & self._bad_qacc) != 0)
        bad |= torch.nan_to_num(qvel, nan=float("inf")).abs().amax(1) > self.max_qvel
        bad |= last[:, 0] < t0.double() + 0.5 * self.dt
        if bool(bad.any()):
            env = torch.nonzero(bad).flatten()
            self.diverged_count += len(env)
            self.reset(env, self._reset_state[env])
        return bad.cpu()

    def close(self) -> None:
        pass
