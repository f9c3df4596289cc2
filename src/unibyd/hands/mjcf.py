"""MJCF hands: a MuJoCo XML file (its own actuators, if any, are kept and define the actuated DoF)."""

from __future__ import annotations

from pathlib import Path

import mujoco

from unibyd.errors import HandError


def load_mjcf(path: Path) -> mujoco.MjSpec:
    """A MuJoCo spec of the MJCF hand at `path`."""
    if not path.is_file():
        raise HandError(f"MJCF file not found: {path}")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except ValueError as e:
        raise HandError(f"MuJoCo cannot read MJCF {path}: {e}") from None
