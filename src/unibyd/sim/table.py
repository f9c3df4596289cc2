"""The table of a demonstration: where its top is and how far it reaches.

A demo may give the table's half extents in the table's own frame in `meta["table_half_extents"]`
(3 values [m], rotated to the world by `table_quat`). GRAB's table is one fixed object whose mesh
measures 0.45 x 0.54 m with a 5.5 mm top plate (half extents 0.225, 0.0027, 0.27 in its frame,
the thin axis turned upright by its `table_quat`): GRAB demos get that footprint. Otherwise the
table is `DEFAULT_HALF` around the object's start, as large as a lab table.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from unibyd.human.demo import HumanDemo
from unibyd.human.objects import ObjectShape
from unibyd.human.rotations import matrices, to_world

GRAB_TABLE_HALF = (0.225, 0.0027, 0.27)
"""Half extents [m] of GRAB's table mesh in its own frame."""
DEFAULT_HALF = (0.6, 0.45)
"""World half extents (x, y) [m] of a table the demo does not describe."""
SLAB_HALF = 0.02
"""Half thickness [m] of the simulated table top."""


@dataclasses.dataclass(frozen=True)
class Table:
    """A horizontal table top: centre (x, y) [m], top height [m], world half extents (x, y) [m]."""

    x: float
    y: float
    top: float
    half_x: float
    half_y: float

    @property
    def terms(self) -> tuple[float, float, float, float, float]:
        return (self.x, self.y, self.top, self.half_x, self.half_y)


def table_of(demo: HumanDemo, shape: ObjectShape | None = None) -> Table:
    """The table of `demo` (module docstring). With the object's `shape`, the top is the object's
    lowest point at the first frame when that lies within 2 cm of `table_pos` (the object rests on
    the table there; GRAB's `table_pos` is off by a few mm)."""
    top = float(demo.table_pos[2])
    if shape is not None:
        low = float(to_world(shape.surface_points, demo.obj_pos[:1], demo.obj_quat[:1])[0, :, 2].min())
        if abs(low - top) < 0.02:
            top = low
    half = demo.meta.get("table_half_extents")
    if half is None and demo.source.upper().startswith("GRAB"):
        half = GRAB_TABLE_HALF
    if half is None:
        return Table(float(demo.obj_pos[0, 0]), float(demo.obj_pos[0, 1]), top, *DEFAULT_HALF)
    rot = matrices(np.asarray(demo.table_quat)[None])[0]
    world = np.abs(rot) @ np.asarray(half, dtype=np.float64)  # half extents of the rotated box
    return Table(float(demo.table_pos[0]), float(demo.table_pos[1]), top, float(world[0]), float(world[1]))
