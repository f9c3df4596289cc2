"""`load_hand`: any hand source -> `HandModel`.

Sources: a built-in name (`unibyd hands` lists them, `_left`/`_right` suffixes pick the side), a URDF
or MJCF path, or `menagerie:NAME[/ENTRY]`.
"""

from __future__ import annotations

import re
from pathlib import Path

import mujoco

from unibyd.errors import HandError
from unibyd.hands import builtin
from unibyd.hands.build import HandBuildConfig, finalize, lateral_axis, prepare
from unibyd.hands.menagerie import PREFIX, menagerie_path
from unibyd.hands.mirror import mirror_spec
from unibyd.hands.mjcf import load_mjcf
from unibyd.hands.morphology import analyse
from unibyd.hands.spec import HandModel, Side
from unibyd.hands.urdf import load_urdf
from unibyd.sim.compile import compile_spec

_LEFT = re.compile(r"(^|[^a-z])(left|lh|l)([^a-z]|$)")
_RIGHT = re.compile(r"(^|[^a-z])(right|rh|r)([^a-z]|$)")


def infer_side(*names: str) -> Side | None:
    """'left' / 'right' when the names say so (`left`, `lh_`, `_l`...), else None."""
    for name in names:
        text = name.lower()
        left, right = bool(_LEFT.search(text)), bool(_RIGHT.search(text))
        if left != right:
            return "left" if left else "right"
    return None


def _raw_spec(source: str) -> tuple[mujoco.MjSpec, str, list[str], Side | None]:
    """(spec, display name, dropped visuals, side given by the source) of a hand source."""
    if source.startswith(PREFIX):
        path = menagerie_path(source)
        label = source.removeprefix(PREFIX).replace("/", "_")
        return load_mjcf(path), label, [], infer_side(label, path.stem)
    if source in builtin.names():
        base, side = builtin.split_name(source)
        return builtin.build_spec(base), base, [], side
    path = Path(source).expanduser()
    if path.suffix.lower() == ".urdf":
        spec, dropped = load_urdf(path)
        return spec, path.stem, dropped, infer_side(path.stem)
    if path.suffix.lower() == ".xml":
        return load_mjcf(path), path.stem, [], infer_side(path.stem)
    if path.exists() or "/" in source or path.suffix:
        raise HandError(f"cannot load hand {source!r}: expected an existing .urdf or .xml (MJCF) file")
    raise HandError(builtin.unknown_message(source))


def load_hand(
    source: str,
    *,
    side: Side | None = None,
    mirror: bool = False,
    config: HandBuildConfig | None = None,
) -> HandModel:
    """Load any hand and make it simulation-ready.

    Args:
        source: built-in name, URDF/MJCF path, or `menagerie:NAME[/ENTRY]`.
        side: the side the source model is (inferred from names when None; 'right' if nothing says).
        mirror: reflect the hand into the other side (a left hand from a right-only model).
        config: gains and options (`HandBuildConfig`).
    """
    cfg = config or HandBuildConfig()
    spec, label, dropped, named_side = _raw_spec(source)
    spec, locked = prepare(spec, label)
    model = compile_spec(spec)
    morph = analyse(model, label)
    hand_side: Side = side or named_side or "right"
    if source in builtin.names() and hand_side == "left":
        hand_side, mirror = "right", not mirror  # built-in hands are written as right hands
    if mirror:
        spec = mirror_spec(spec, lateral_axis(model, morph))
        model = compile_spec(spec)
        morph = analyse(model, label)
        hand_side = "left" if hand_side == "right" else "right"
        if source not in builtin.names():
            label = f"{label}_mirrored"
    name = label if source not in builtin.names() else f"{label}_{hand_side}"
    return finalize(spec, morph, name=name, side=hand_side, source=source, cfg=cfg, locked=locked, dropped=dropped)
