"""Sensors that make every task quantity part of MuJoCo's `sensordata`, so a batched backend reads
them all in one gather (no per-env Python work).

Per hand side `s` (names prefixed `s/`):
- `wrist_pos`, `wrist_quat`, `wrist_linvel`, `wrist_angvel`: the hand's root body, world frame
  (position [m], quaternion w x y z, velocities [m/s], [rad/s]);
- `tip_<role>`: fingertip site position [m];
- `tipforce_<role>`: contacts of the fingertip link (its subtree) with the object: 1 value, the number
  of contacts, then 3 values, their net force [N] in the world frame (the force the object exerts on
  the fingertip is minus this: MuJoCo reports the force of the first party on the second);
- `fingercontact_<role>`: the number of contacts of any link of that finger (the subtree of its first
  moving link) with the object;
- `touch`: the number of contacts between any link of the hand and the object;
- `tiplink_<role>_pos`, `tiplink_<role>_quat`: the frame of each fingertip's link (body frame), for
  the distance from that link to the object (`mdp.proximity`);
- `torque_<joint>`: actuator force on each hand joint [N m] or [N].

Object (when there is one): `object_pos`, `object_quat`, `object_linvel`, `object_angvel` of its body
frame (the frame the demo's object pose describes), world frame.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from unibyd.hands.spec import HandModel

_FOUND, _FORCE = 1, 2  # contact sensor data bits: found, force
_NETFORCE = 3  # contact sensor reduction: net force over all matching contacts
_FRAME = {
    "pos": mujoco.mjtSensor.mjSENS_FRAMEPOS,
    "quat": mujoco.mjtSensor.mjSENS_FRAMEQUAT,
    "linvel": mujoco.mjtSensor.mjSENS_FRAMELINVEL,
    "angvel": mujoco.mjtSensor.mjSENS_FRAMEANGVEL,
}


def _frame_sensors(spec: mujoco.MjSpec, prefix: str, objtype: mujoco.mjtObj, objname: str) -> None:
    """Pose and velocity sensors of a frame (`mjOBJ_XBODY`: the body frame; `mjOBJ_BODY` would be its
    inertial frame)."""
    for key, kind in _FRAME.items():
        spec.add_sensor(name=f"{prefix}_{key}", type=kind, objtype=objtype, objname=objname)


def _contact_sensor(spec: mujoco.MjSpec, name: str, subtree: str, obj: str, data: int, reduce: int) -> None:
    spec.add_sensor(
        name=name, type=mujoco.mjtSensor.mjSENS_CONTACT, objtype=mujoco.mjtObj.mjOBJ_XBODY, objname=subtree,
        reftype=mujoco.mjtObj.mjOBJ_BODY, refname=obj, intprm=[data, reduce, 1],
    )  # fmt: skip


def add_task_sensors(spec: mujoco.MjSpec, hands: dict[str, HandModel], with_object: bool) -> None:
    """Add the sensors listed in the module docstring to a scene spec whose hands are attached."""
    for side, hand in hands.items():
        morph = hand.morphology
        _frame_sensors(spec, f"{side}/wrist", mujoco.mjtObj.mjOBJ_XBODY, f"{side}/{morph.root}")
        for finger in morph.fingers:
            spec.add_sensor(
                name=f"{side}/tip_{finger.role}", type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
                objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"{side}/tip_{finger.role}",
            )  # fmt: skip
        if with_object:
            for finger in morph.fingers:
                _contact_sensor(
                    spec, f"{side}/tipforce_{finger.role}", f"{side}/{finger.tip.body}", "object",
                    _FOUND | _FORCE, _NETFORCE,
                )  # fmt: skip
                _contact_sensor(
                    spec, f"{side}/fingercontact_{finger.role}", f"{side}/{finger.bodies[0]}", "object", _FOUND, 0
                )
            _contact_sensor(spec, f"{side}/touch", f"{side}/{morph.root}", "object", _FOUND, 0)
            for finger in morph.fingers:
                for key in ("pos", "quat"):
                    spec.add_sensor(
                        name=f"{side}/tiplink_{finger.role}_{key}", type=_FRAME[key],
                        objtype=mujoco.mjtObj.mjOBJ_XBODY, objname=f"{side}/{finger.tip.body}",
                    )  # fmt: skip
        for j in range(hand.model.njnt):
            name = hand.model.joint(j).name
            spec.add_sensor(
                name=f"{side}/torque_{name}", type=mujoco.mjtSensor.mjSENS_JOINTACTFRC,
                objtype=mujoco.mjtObj.mjOBJ_JOINT, objname=f"{side}/{name}",
            )  # fmt: skip
    if with_object:
        _frame_sensors(spec, "object", mujoco.mjtObj.mjOBJ_XBODY, "object")


@dataclasses.dataclass(frozen=True)
class SensorMap:
    """Where each named sensor's values are in `sensordata`."""

    adr: dict[str, int]
    dim: dict[str, int]

    @classmethod
    def of(cls, model: mujoco.MjModel) -> SensorMap:
        names = [model.sensor(i).name for i in range(model.nsensor)]
        return cls(
            {n: int(model.sensor_adr[i]) for i, n in enumerate(names)},
            {n: int(model.sensor_dim[i]) for i, n in enumerate(names)},
        )

    def columns(self, *names: str) -> np.ndarray:
        """`sensordata` indices of the named sensors, concatenated in the given order."""
        missing = [n for n in names if n not in self.adr]
        if missing:
            raise KeyError(f"no sensor {missing} in the scene; it has {sorted(self.adr)}")
        return np.concatenate([np.arange(self.adr[n], self.adr[n] + self.dim[n]) for n in names]).astype(np.int64)
