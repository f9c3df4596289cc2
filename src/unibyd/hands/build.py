"""Turn a raw hand spec (from URDF, MJCF, Menagerie or the built-in generator) into a `HandModel`.

Steps: name anonymous elements, drop a free joint on the root, lock the trunk (wrist) joints of the
source model, analyse the morphology, optionally mirror, then add fingertip and keypoint sites,
exclude contacts between links that touch by construction, add position actuators and the 6-DoF
actuated floating wrist.

Gains (`HandBuildConfig`): a finger actuator reaches its force limit (the URDF `effort`, the MJCF
`actuatorfrcrange`, or a default) at `finger_hold_error` from its target: `kp = effort / error`,
critically damped (`dampratio = 1`); where that servo would be slower than
`min_finger_bandwidth_hz` on the link's inertia (heavy links, efforts missing from the source), kp
and the effort are raised to that bandwidth. An explicit spring is stable for `omega * dt < 2`; we keep
`omega * dt <= 0.3` by raising the joint armature (the reflected rotor inertia a real geared motor
has anyway) to `kp (dt / 0.3)^2` where the link alone is lighter. The wrist is a stiff arm: each
wrist axis is a position servo of bandwidth `wrist_bandwidth_hz` on the inertia it moves.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from unibyd.errors import HandError
from unibyd.hands.morphology import Morphology, home_qpos, trunk_joints
from unibyd.hands.spec import WRIST_JOINTS, HandModel, Side
from unibyd.sim.compile import compile_spec

ROLE_COLOURS: dict[str, tuple[float, float, float, float]] = {
    "thumb": (0.9, 0.1, 0.1, 1.0),
    "index": (0.1, 0.7, 0.1, 1.0),
    "middle": (0.1, 0.3, 0.95, 1.0),
    "ring": (0.95, 0.75, 0.0, 1.0),
    "little": (0.7, 0.1, 0.8, 1.0),
}
SITE_GROUP = 4  # hidden by default in the viewer


@dataclasses.dataclass(frozen=True)
class HandBuildConfig:
    """How a hand is made simulation-ready."""

    timestep: float = 0.002
    """Physics timestep [s] the gains are made stable for."""
    finger_hold_error_rad: float = 0.2
    """Hinge target error [rad] at which a finger actuator exerts its full effort."""
    finger_hold_error_m: float = 0.01
    """Slide target error [m] at which a jaw actuator exerts its full effort."""
    default_effort_nm: float = 1.0
    """Hinge effort [N m] when the source gives none."""
    default_effort_n: float = 20.0
    """Slide effort [N] when the source gives none."""
    min_finger_bandwidth_hz: float = 4.0
    """No finger servo is slower than this [Hz] on its link inertia (raises kp and effort if needed)."""
    wrist_bandwidth_hz: float = 10.0
    """Natural frequency [Hz] of the wrist position servos."""
    gravity_compensation: bool = True
    """Compensate the hand's own weight, as the arm carrying it does (object forces unaffected)."""
    coupling_solimp: tuple[float, float, float] | None = (0.99, 0.999, 0.001)
    """`solimp` (d0, d_width, width) of the joint equalities that couple mimic joints (four-bar
    linkages), with `solref` (2 timesteps, 1): a linkage is rigid. With MuJoCo's defaults (0.9, 0.95,
    0.001; 0.02 s) a 2 N load on each Inspire fingertip bends a coupled joint 0.44 rad off its
    coupling (and out of its range); with these 0.007 rad (`tests/hands/test_coupling.py`). None keeps
    the source's values."""


def _compile(spec: mujoco.MjSpec, name: str) -> mujoco.MjModel:
    try:
        return compile_spec(spec)
    except ValueError as e:
        raise HandError(f"hand {name!r} does not compile in MuJoCo: {e}") from None


def prepare(spec: mujoco.MjSpec, name: str) -> tuple[mujoco.MjSpec, list[str]]:
    """Normalise a raw spec in place: names, no root free joint, trunk locked; returns the locked joints."""
    for i, body in enumerate(spec.bodies):
        if not body.name:
            body.name = f"body{i}"
    for i, joint in enumerate(spec.joints):
        if not joint.name:
            joint.name = f"joint{i}"
    for i, act in enumerate(spec.actuators):
        if not act.name:
            act.name = f"actuator{i}"
    for joint in list(spec.joints):
        if joint.type == mujoco.mjtJoint.mjJNT_FREE:
            spec.delete(joint)
    taken = {j.name for j in spec.joints} & set(WRIST_JOINTS)
    if taken:
        raise HandError(f"hand {name!r} already has joints named {sorted(taken)}; these names are reserved")
    for key in list(spec.keys):
        spec.delete(key)
    model = _compile(spec, name)
    locked = trunk_joints(model)
    for jname in locked:
        joint = spec.joint(jname)
        for act in list(spec.actuators):
            if act.target == jname:
                spec.delete(act)
        spec.delete(joint)
    return spec, locked


def lateral_axis(model: mujoco.MjModel, morph: Morphology) -> int:
    """Root-frame axis along which the fingertips spread (the natural mirror-plane normal)."""
    data = mujoco.MjData(model)
    data.qpos[:] = home_qpos(model)
    mujoco.mj_kinematics(model, data)
    tips = []
    for f in morph.fingers:
        b = model.body(f.tip.body).id
        tips.append(data.xmat[b].reshape(3, 3) @ np.array(f.tip.local_pos) + data.xpos[b])
    others = [t for t, f in zip(tips, morph.fingers, strict=True) if f.role != "thumb"]
    pts = np.array(others if len(others) >= 2 else tips)
    root = model.body(morph.root).id
    local = (pts - data.xpos[root]) @ data.xmat[root].reshape(3, 3)
    direction = np.linalg.svd(local - local.mean(axis=0), full_matrices=False)[2][0]
    return int(np.argmax(np.abs(direction)))


def _effort(joint: mujoco.MjsJoint, cfg: HandBuildConfig) -> float:
    effort = float(max(abs(joint.actfrcrange[0]), abs(joint.actfrcrange[1])))
    if effort > 0:
        return effort
    return cfg.default_effort_n if joint.type == mujoco.mjtJoint.mjJNT_SLIDE else cfg.default_effort_nm


def _add_sites(spec: mujoco.MjSpec, model: mujoco.MjModel, morph: Morphology) -> None:
    for f in morph.fingers:
        colour = ROLE_COLOURS.get(f.role, (0.5, 0.5, 0.5, 1.0))
        spec.body(f.tip.body).add_site(
            name=f"tip_{f.role}", pos=list(f.tip.local_pos), size=[0.004, 0, 0], rgba=list(colour), group=SITE_GROUP
        )
        for k, body in enumerate(f.bodies):
            b = model.body(body).id
            joints = range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b])
            pos = model.jnt_pos[joints[0]] if len(joints) else np.zeros(3)
            spec.body(body).add_site(name=f"kp_{f.role}_{k}", pos=list(pos), size=[0.003, 0, 0], group=SITE_GROUP)
    spec.body(morph.palm).add_site(name="kp_palm", size=[0.003, 0, 0], group=SITE_GROUP)
    spec.body(morph.root).add_site(name="kp_wrist", size=[0.003, 0, 0], group=SITE_GROUP)


def _exclude_touching(spec: mujoco.MjSpec, model: mujoco.MjModel) -> list[tuple[str, str]]:
    """Exclude contacts between hand links that already touch in the construction pose."""
    data = mujoco.MjData(model)
    data.qpos[:] = home_qpos(model)
    mujoco.mj_forward(model, data)
    pairs: set[tuple[str, str]] = set()
    for c in data.contact[: data.ncon]:
        b1, b2 = model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]
        if b1 != b2:
            n1, n2 = sorted((model.body(b1).name, model.body(b2).name))
            pairs.add((n1, n2))
    for n1, n2 in sorted(pairs):
        spec.add_exclude(bodyname1=n1, bodyname2=n2)
    return sorted(pairs)


def _mass_matrix(model: mujoco.MjModel) -> np.ndarray:
    """Joint-space inertia (nv, nv) at the home pose."""
    data = mujoco.MjData(model)
    data.qpos[:] = home_qpos(model)
    mujoco.mj_forward(model, data)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    return mass


def _add_wrist_joints(spec: mujoco.MjSpec, root: str) -> None:
    body = spec.body(root)
    kinds = [mujoco.mjtJoint.mjJNT_SLIDE] * 3 + [mujoco.mjtJoint.mjJNT_HINGE] * 3
    for jname, axis, kind in zip(WRIST_JOINTS, [*np.eye(3), *np.eye(3)], kinds, strict=True):
        body.add_joint(name=jname, type=kind, axis=list(axis))


def _add_actuators(spec: mujoco.MjSpec, model: mujoco.MjModel, joints: tuple[str, ...], cfg: HandBuildConfig) -> None:
    """Wrist servos, then (when `joints` is not empty) one position actuator per finger joint."""
    mass = _mass_matrix(model)
    omega = 2 * np.pi * cfg.wrist_bandwidth_hz
    for jname in WRIST_JOINTS:
        dof = model.jnt_dofadr[model.joint(jname).id]
        inertia = float(mass[dof, dof])
        if spec.joint(jname).type == mujoco.mjtJoint.mjJNT_HINGE:
            # the three wrist hinges are Euler angles: their inertia block loses rank as wrist_ry nears
            # +-90 deg (measured: MuJoCo's factorisation failed at 68 deg on the light gripper). An
            # armature equal to the hand's own inertia about each axis keeps it well conditioned.
            spec.joint(jname).armature = inertia
            inertia *= 2.0
        act = spec.add_actuator(name=f"act_{jname}", target=jname, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=inertia * omega**2, dampratio=1.0)
    for jname in joints:
        joint = spec.joint(jname)
        jid = model.joint(jname).id
        slide = joint.type == mujoco.mjtJoint.mjJNT_SLIDE
        hold = cfg.finger_hold_error_m if slide else cfg.finger_hold_error_rad
        dof = model.jnt_dofadr[jid]
        link_inertia = mass[dof, dof] - model.dof_armature[dof]
        kp = max(_effort(joint, cfg) / hold, link_inertia * (2 * np.pi * cfg.min_finger_bandwidth_hz) ** 2)
        effort = kp * hold
        joint.armature = max(float(joint.armature), kp * (cfg.timestep / 0.3) ** 2 - link_inertia, 0.0)
        act = spec.add_actuator(name=f"act_{jname}", target=jname, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=kp, dampratio=1.0, inheritrange=bool(model.jnt_limited[jid]))
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = np.array([-effort, effort])


def finalize(
    spec: mujoco.MjSpec,
    morph: Morphology,
    *,
    name: str,
    side: Side,
    source: str,
    cfg: HandBuildConfig,
    locked: list[str],
    dropped: list[str],
) -> HandModel:
    """Sites, contact exclusions, actuators and the floating wrist on an analysed spec."""
    model = _compile(spec, name)
    _add_sites(spec, model, morph)
    _exclude_touching(spec, model)
    if cfg.gravity_compensation:
        for body in spec.bodies:
            if body.name != "world":
                body.gravcomp = 1.0
    if cfg.coupling_solimp is not None:
        for eq in spec.equalities:
            if eq.type == mujoco.mjtEq.mjEQ_JOINT:
                eq.solref = [2.0 * cfg.timestep, 1.0]  # MuJoCo keeps it >= 2 timesteps of the scene
                eq.solimp = [*cfg.coupling_solimp, 0.5, 2.0]
    spec.option.timestep = cfg.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    _add_wrist_joints(spec, morph.root)
    with_wrist = _compile(spec, name)
    _add_actuators(spec, with_wrist, () if model.nu else morph.actuated_joints, cfg)
    spec.modelname = name
    final = _compile(spec, name)
    return HandModel(
        name=name,
        side=side,
        source=source,
        spec=spec,
        model=final,
        morphology=morph,
        locked_joints=tuple(locked),
        dropped_visuals=tuple(dropped),
    )
