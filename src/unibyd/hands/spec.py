"""`HandModel`: a simulation-ready MuJoCo hand with a 6-DoF actuated floating wrist and its morphology.

Layout of every compiled hand model:

- `qpos[0:6]` / `qvel[0:6]`: the wrist: translations `wrist_tx, wrist_ty, wrist_tz` [m] along the
  root frame axes, then rotations `wrist_rx, wrist_ry, wrist_rz` [rad] (applied in that order);
- then the finger joints of the source model, mimic followers included;
- actuators: 6 wrist position actuators, then one position actuator per actuated finger joint
  (or the source model's own actuators), in the order of `morphology.actuated_joints`;
- sites `tip_<role>` at the fingertips, `kp_<role>_<k>` at the joints of each finger (k = 0 at the
  base), `kp_palm` at the palm origin and `kp_wrist` at the root origin.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Literal

import mujoco
import numpy as np

from unibyd.hands.geometry import FloatArray
from unibyd.hands.morphology import Morphology, home_qpos

Side = Literal["left", "right"]
WRIST_JOINTS: tuple[str, ...] = ("wrist_tx", "wrist_ty", "wrist_tz", "wrist_rx", "wrist_ry", "wrist_rz")


@dataclasses.dataclass
class HandModel:
    """A robot hand ready to simulate: compiled `model`, editable `spec`, and `morphology`."""

    name: str
    side: Side
    source: str
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    morphology: Morphology
    locked_joints: tuple[str, ...] = ()
    dropped_visuals: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        m = self.model
        self.wrist_qpos_adr = np.array([m.jnt_qposadr[m.joint(j).id] for j in WRIST_JOINTS])
        self.wrist_dof_adr = np.array([m.jnt_dofadr[m.joint(j).id] for j in WRIST_JOINTS])
        self.wrist_actuators = np.array([m.actuator(f"act_{j}").id for j in WRIST_JOINTS])
        self.finger_actuators = np.array([a for a in range(m.nu) if a not in set(self.wrist_actuators.tolist())])
        self.fingertip_sites = np.array([m.site(f"tip_{f.role}").id for f in self.morphology.fingers])

    @property
    def fingertip_roles(self) -> list[str]:
        """Roles of the fingertips, in the order of `fingertip_sites`."""
        return [f.role for f in self.morphology.fingers]

    def home_qpos(self) -> FloatArray:
        """Construction pose (nq,): wrist at the origin, finger joints at 0 clamped into their ranges."""
        return home_qpos(self.model)

    def ctrl_for(self, qpos: FloatArray) -> FloatArray:
        """Position-actuator targets (nu,) that hold the configuration `qpos` (nq,)."""
        data = mujoco.MjData(self.model)
        data.qpos[:] = qpos
        mujoco.mj_forward(self.model, data)
        ctrl = data.actuator_length.copy()
        lo, hi = self.model.actuator_ctrlrange.T
        limited = self.model.actuator_ctrllimited.astype(bool)
        ctrl[limited] = np.clip(ctrl[limited], lo[limited], hi[limited])
        return ctrl

    def home_ctrl(self) -> FloatArray:
        """Targets (nu,) that hold the home pose: the zero action of the position-controlled hand."""
        return self.ctrl_for(self.home_qpos())

    def make_data(self) -> mujoco.MjData:
        """An `MjData` at the home pose with the home targets set."""
        data = mujoco.MjData(self.model)
        data.qpos[:] = self.home_qpos()
        data.ctrl[:] = self.home_ctrl()
        mujoco.mj_forward(self.model, data)
        return data

    def fingertips(self, data: mujoco.MjData) -> FloatArray:
        """World fingertip positions (N_finger, 3) [m], in the order of `fingertip_roles`."""
        return data.site_xpos[self.fingertip_sites].copy()

    def describe(self) -> dict[str, Any]:
        """A JSON-ready summary: name, side, descriptor, fingertips (role, link, position at home)."""
        data = self.make_data()
        morph = self.morphology
        return {
            "name": self.name,
            "side": self.side,
            "source": self.source,
            "n_fingers": morph.n_fingers,
            "dof": morph.dof,
            "n_bodies": morph.n_bodies,
            "descriptor": [int(x) for x in morph.descriptor],
            "palm": morph.palm,
            "palm_joints": list(morph.palm_joints),
            "actuated_joints": list(morph.actuated_joints),
            "mimic_joints": [dataclasses.asdict(mj) for mj in morph.mimic],
            "locked_wrist_joints": list(self.locked_joints),
            "mass_kg": round(float(self.model.body_subtreemass[1]), 4),
            "fingertips": [
                {
                    "role": f.role,
                    "link": f.tip.body,
                    "role_from": f.role_source,
                    "n_joints": len(f.joints),
                    "position": [round(float(x), 5) for x in pos],
                }
                for f, pos in zip(morph.fingers, self.fingertips(data), strict=True)
            ],
        }
