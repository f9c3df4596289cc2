"""MuJoCo's `MjSpec.compile`, without the one warning that says nothing about a model: meshes
exported without usable texture coordinates (e.g. the Shadow hand's collision OBJs) make MuJoCo's
OBJ decoder warn "invalid or missing face texture coordinate ... discarding texture coordinates" on
every load. No hand, object or scene of this project is textured, so nothing is lost; every other
warning still shows."""

from __future__ import annotations

import warnings

import mujoco

TEXCOORD_WARNING = r"obj_decoder: invalid or missing face texture coordinate"
"""The start of the message silenced (a regular expression, as `warnings.filterwarnings` takes)."""


def compile_spec(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """`spec.compile()`, with MuJoCo's texture-coordinate warning of OBJ meshes silenced. Raises
    what `compile` raises (`ValueError` for a model that does not compile)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=TEXCOORD_WARNING, category=UserWarning)
        return spec.compile()
