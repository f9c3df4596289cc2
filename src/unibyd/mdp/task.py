"""`Task`: one demonstration retargeted to one hand (or a pair) in its simulation scene, with the
expert's per-frame targets: what a vector env runs.
"""

from __future__ import annotations

import dataclasses

from unibyd.hands.spec import HandModel
from unibyd.human.objects import ObjectShape
from unibyd.mdp.targets import ExpertTargets
from unibyd.retarget.expert import ExpertTrajectory
from unibyd.sim.grip import GripConfig
from unibyd.sim.physics import PhysicsConfig
from unibyd.sim.scene import Scene, build_scene
from unibyd.sim.table import Table


@dataclasses.dataclass
class Task:
    """A named task: `scene` (built at the expert's control rate), the `expert`, its `targets`, and
    the object `shape` and `table` the scene was built with (for rendering)."""

    name: str
    scene: Scene
    expert: ExpertTrajectory
    targets: ExpertTargets
    shape: ObjectShape | None = None
    table: Table | None = None

    @classmethod
    def build(
        cls,
        name: str,
        hands: dict[str, HandModel],
        expert: ExpertTrajectory,
        shape: ObjectShape | None,
        table: Table | None,
        physics: PhysicsConfig = PhysicsConfig(),
        grip: GripConfig = GripConfig(),
    ) -> Task:
        """The scene of `hands`, the object `shape` and `table` at the expert's rate, and its targets."""
        if expert.num_steps < 2:
            raise ValueError(f"task {name!r}: the expert has {expert.num_steps} frame(s); a task needs at least 2")
        scene = build_scene(hands, shape, table, expert.obj_pos[0], physics=physics.at_rate(expert.fps))
        return cls(name, scene, expert, ExpertTargets.build(scene, expert, shape, grip), shape, table)

    @property
    def num_frames(self) -> int:
        return self.expert.num_steps
