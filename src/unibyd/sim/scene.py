"""Task scene: a table, the demo's object and one or two robot hands in one MuJoCo model.

- Table: a box whose top is at the table's height, over its footprint (`sim.table.Table`).
- Object: body `object` with a free joint; the visual mesh (no collisions, group 1) and its convex
  collision pieces (group 3), or a primitive. Mass from `ObjectGeometry.mass`, else its density.
  An articulated object's moving part is the child body `object_part` on the hinge `object_hinge`
  (axis, limits, damping and friction of `ObjectGeometry.joint`), with its own mesh and pieces.
- Hands: each `HandModel`'s spec attached under the prefix `<side>/` (`right/wrist_tx`, ...).

Retargeting uses it to measure penetration with MuJoCo's own collision detection. Given a
`PhysicsConfig`, the scene is ready to simulate: its solver options and object contact properties
are set, and the task sensors of `sim.sensors` are added (`Scene.sensors` says where they are).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import mujoco
import numpy as np

from unibyd.errors import UniBYDError
from unibyd.hands.spec import HandModel
from unibyd.human.objects import ObjectShape
from unibyd.sim.compile import compile_spec
from unibyd.sim.physics import PhysicsConfig
from unibyd.sim.sensors import SensorMap, add_task_sensors
from unibyd.sim.table import SLAB_HALF, Table

_PRIMITIVES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
}
OBJECT_COLOUR = (0.75, 0.75, 0.8, 1.0)
PART_BODY = "object_part"
"""The moving part of an articulated object: a child body of `object`."""
HINGE = "object_hinge"
"""Its revolute joint."""


class SceneError(UniBYDError, ValueError):
    """A scene cannot be built from the given hands and object."""


@dataclasses.dataclass
class Scene:
    """A compiled scene and where its parts are."""

    model: mujoco.MjModel
    spec: mujoco.MjSpec
    hands: dict[str, HandModel]  # side -> hand
    hand_qpos: dict[str, np.ndarray]  # side -> scene qpos addresses of the hand's own qpos (hand order)
    hand_geoms: dict[str, np.ndarray]  # side -> geom ids of the hand
    object_qpos: int  # address of the object's free joint (7 values: pos, quat wxyz); -1 without object
    object_geoms: np.ndarray
    table_geom: int  # -1 without a table
    physics: PhysicsConfig | None = None  # None: a kinematic scene (no task sensors)
    sensors: SensorMap | None = None
    hinge_qpos: int = -1  # address of an articulated object's hinge (its angle [rad]); -1 for a rigid one
    hinge_dof: int = -1  # its address in qvel; -1 for a rigid object

    @property
    def object_body(self) -> int:
        """Body id of the object; -1 without one."""
        return int(self.model.body("object").id) if self.object_qpos >= 0 else -1

    @property
    def object_dof(self) -> int:
        """Address of the object's free joint in qvel (linear, then body-frame angular velocity); -1 without one."""
        return int(self.model.jnt_dofadr[self.model.joint("object_free").id]) if self.object_qpos >= 0 else -1

    def set_pose(
        self, data: mujoco.MjData, hand_qpos: dict[str, np.ndarray], obj_pos=None, obj_quat=None, obj_angle=None
    ) -> None:
        """Write hand configurations (side -> hand-model qpos), the object pose and (articulated objects)
        its joint angle [rad] into `data`."""
        for side, q in hand_qpos.items():
            data.qpos[self.hand_qpos[side]] = q
        if self.object_qpos >= 0 and obj_pos is not None:
            data.qpos[self.object_qpos : self.object_qpos + 3] = obj_pos
            data.qpos[self.object_qpos + 3 : self.object_qpos + 7] = obj_quat
        if self.hinge_qpos >= 0 and obj_angle is not None:
            data.qpos[self.hinge_qpos] = obj_angle

    def penetration(self, data: mujoco.MjData) -> dict[str, tuple[float, float]]:
        """Deepest hand-object and hand-table penetration per hand side [m] (0 when none), after
        `mj_forward` / `mj_collision` on `data`."""
        out = {side: [0.0, 0.0] for side in self.hands}
        obj = set(self.object_geoms.tolist())
        owner = {int(g): side for side, gs in self.hand_geoms.items() for g in gs}
        for c in data.contact[: data.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            side = owner.get(g1, owner.get(g2))
            other = g2 if g1 in owner else g1
            if side is None or other in owner:
                continue
            slot = 0 if other in obj else 1 if other == self.table_geom else None
            if slot is not None:
                out[side][slot] = max(out[side][slot], -float(c.dist))
        return {side: (v[0], v[1]) for side, v in out.items()}

    def worst_penetration(
        self,
        data: mujoco.MjData,
        hand_qpos: dict[str, np.ndarray],
        obj_pos: np.ndarray,
        obj_quat: np.ndarray,
        obj_angle: np.ndarray | None = None,
    ) -> dict[str, tuple[float, float]]:
        """`penetration` maximised over frames: hand-model qpos (T, nq) per side, object pose (T, 3),
        (T, 4) and joint angle (T,) [rad] (articulated objects); leaves `data` at the last frame."""
        worst = {side: (0.0, 0.0) for side in self.hands}
        for t in range(len(obj_pos)):
            angle = None if obj_angle is None else obj_angle[t]
            self.set_pose(data, {side: q[t] for side, q in hand_qpos.items()}, obj_pos[t], obj_quat[t], angle)
            mujoco.mj_kinematics(self.model, data)
            mujoco.mj_collision(self.model, data)
            for side, (obj, top) in self.penetration(data).items():
                worst[side] = (max(worst[side][0], obj), max(worst[side][1], top))
        return worst


def _add_object(spec: mujoco.MjSpec, shape: ObjectShape, pos: np.ndarray, physics: PhysicsConfig | None) -> None:
    geom = shape.geometry
    density = geom.density if physics is None or physics.object_density is None else physics.object_density
    contact = {} if physics is None else {"friction": list(physics.object_friction), "condim": physics.object_condim}
    body = spec.worldbody.add_body(name="object", pos=list(pos))
    body.add_freejoint(name="object_free")
    if geom.kind != "mesh":
        size = [*geom.size, 0.0, 0.0][:3]
        body.add_geom(
            name="object_collision0", type=_PRIMITIVES[geom.kind], size=size, density=density,
            rgba=list(OBJECT_COLOUR), **contact,
        )  # fmt: skip
        return
    _add_mesh_geoms(spec, body, shape, "object", density, contact)
    joint, child = geom.joint, shape.child
    if joint is None or child is None:
        return
    part = body.add_body(name=PART_BODY, pos=list(joint.pos), quat=list(joint.quat))
    damping = joint.damping if physics is None or physics.hinge_damping is None else physics.hinge_damping
    friction = joint.friction if physics is None or physics.hinge_friction is None else physics.hinge_friction
    limited = bool(np.isfinite(joint.lower) and np.isfinite(joint.upper))
    part.add_joint(
        name=HINGE, type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(joint.axis), damping=[damping], frictionloss=friction,
        range=list(np.degrees([joint.lower, joint.upper]) if spec.compiler.degree else [joint.lower, joint.upper])
        if limited else [0.0, 0.0],  # a spec's angles are in degrees unless its compiler says radians
        limited=mujoco.mjtLimited.mjLIMITED_TRUE if limited else mujoco.mjtLimited.mjLIMITED_FALSE,
    )  # fmt: skip
    _add_mesh_geoms(spec, part, child, PART_BODY, density, contact)


def _add_mesh_geoms(
    spec: mujoco.MjSpec, body: mujoco.MjsBody, shape: ObjectShape, name: str, density: float, contact: dict
) -> None:
    """A part's visual mesh (`<name>_visual`, no collisions) and its convex pieces (`<name>_collision<k>`)."""
    assert shape.mesh_path is not None
    scale = list(shape.geometry.scale)
    spec.add_mesh(name=f"{name}_visual", file=str(shape.mesh_path), scale=scale)
    body.add_geom(
        name=f"{name}_visual", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{name}_visual",
        contype=0, conaffinity=0, group=1, density=0, rgba=list(OBJECT_COLOUR),
    )  # fmt: skip
    for i, piece in enumerate(shape.collision_paths):
        spec.add_mesh(name=f"{name}_piece{i}", file=str(piece), scale=scale)
        body.add_geom(
            name=f"{name}_collision{i}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{name}_piece{i}",
            group=3, density=density, rgba=[0.4, 0.6, 0.9, 0.4], **contact,
        )  # fmt: skip


def _part_masses(shape: ObjectShape, physics: PhysicsConfig | None) -> dict[str, float]:
    """Body name -> the mass it must have [kg] (parts without a mass hint keep their density's)."""
    joint = shape.geometry.joint
    masses = {"object": shape.geometry.mass} | ({PART_BODY: joint.mass} if joint is not None else {})
    known = {k: v for k, v in masses.items() if v is not None}
    if physics is not None and physics.object_mass is not None:  # the whole object's mass, shared as the hints
        if len(known) == len(masses):
            total = sum(known.values())
            return {k: v * physics.object_mass / total for k, v in known.items()}
        return {"object": physics.object_mass} if joint is None else {}
    return known


def build_scene(
    hands: dict[str, HandModel],
    shape: ObjectShape | None = None,
    table: Table | None = None,
    object_pos: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0),
    physics: PhysicsConfig | None = None,
) -> Scene:
    """Compile a scene of `hands` (side -> hand), the object of `shape` starting at `object_pos`
    [m], and `table` (none when None); with `physics`, ready to simulate (settings and sensors)."""
    spec = mujoco.MjSpec()
    (physics or PhysicsConfig()).apply(spec)
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 1280, 960
    spec.visual.headlight.ambient = np.array([0.35, 0.35, 0.35], dtype=np.float32)
    spec.visual.headlight.diffuse = np.array([0.5, 0.5, 0.5], dtype=np.float32)
    spec.add_texture(
        name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.85, 0.88, 0.92], rgb2=[0.45, 0.5, 0.58], width=64, height=64,
    )  # fmt: skip
    world = spec.worldbody
    world.add_light(pos=[0.3, 0.6, 2.5], dir=[0, -0.2, -1], diffuse=[0.7, 0.7, 0.7])
    world.add_light(pos=[-0.6, -0.4, 2.0], dir=[0.3, 0.2, -1], diffuse=[0.3, 0.3, 0.3])
    pos = np.asarray(object_pos, dtype=np.float64)
    if table is not None:
        world.add_geom(
            name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=[table.half_x, table.half_y, SLAB_HALF],
            pos=[table.x, table.y, table.top - SLAB_HALF], rgba=[0.55, 0.45, 0.35, 1],
        )  # fmt: skip
    if shape is not None:
        _add_object(spec, shape, pos, physics)
    for side, hand in hands.items():
        spec.attach(hand.spec.copy(), prefix=f"{side}/", frame=world.add_frame())
    if physics is not None:
        add_task_sensors(spec, hands, shape is not None)
    try:
        model = compile_spec(spec)
    except ValueError as e:
        raise SceneError(f"cannot build the scene: {e}") from None
    masses = _part_masses(shape, physics) if shape is not None else {}
    if masses:
        for name, mass in masses.items():
            factor = mass / float(model.body_mass[model.body(name).id])
            for g in spec.geoms:
                if g.name.startswith(f"{name}_collision"):
                    g.density = g.density * factor
        model = compile_spec(spec)
    hand_qpos, hand_geoms = {}, {}
    for side, hand in hands.items():
        hm = hand.model
        adr = np.zeros(hm.nq, dtype=np.int64)
        for j in range(hm.njnt):
            sj = model.joint(f"{side}/{hm.joint(j).name}").id
            n = 1  # hand joints are hinges and slides
            adr[hm.jnt_qposadr[j] : hm.jnt_qposadr[j] + n] = model.jnt_qposadr[sj]
        hand_qpos[side] = adr
        hand_geoms[side] = np.array(
            [g for g in range(model.ngeom) if model.body(model.geom_bodyid[g]).name.startswith(f"{side}/")]
        )
    obj_q = int(model.jnt_qposadr[model.joint("object_free").id]) if shape is not None else -1
    obj_geoms = np.array(
        [g for g in range(model.ngeom) if model.geom(g).name.startswith(("object_collision", f"{PART_BODY}_collision"))]
    )
    table_geom = model.geom("table").id if table is not None else -1
    sensors = SensorMap.of(model) if physics is not None else None
    hinge = model.joint(HINGE).id if shape is not None and shape.geometry.joint is not None else -1
    return Scene(
        model, spec, dict(hands), hand_qpos, hand_geoms, obj_q, obj_geoms, table_geom, physics, sensors,
        int(model.jnt_qposadr[hinge]) if hinge >= 0 else -1, int(model.jnt_dofadr[hinge]) if hinge >= 0 else -1,
    )  # fmt: skip
