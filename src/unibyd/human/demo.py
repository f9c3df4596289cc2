"""`HumanDemo`: one or two human hands and one object over time, with `.npz` I/O.

The file layout is documented in `docs/human.md`; a one-hand file is exactly the layout of the GRAB
files in `../shared/data/grab_s1` (plus optional keys), so those load as they are.
"""

from __future__ import annotations

import dataclasses
import io
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from unibyd.errors import DemoError
from unibyd.fileio import atomic_write
from unibyd.human.objects import ObjectGeometry, ObjectShape, search_dirs

FloatArray = npt.NDArray[np.float64]
Side = Literal["left", "right"]
SIDES: tuple[Side, ...] = ("right", "left")
FORMAT_VERSION = 1


@dataclasses.dataclass
class HandTrack:
    """One human hand over T frames, world frame (z up)."""

    side: Side
    joints: FloatArray
    """MANO-21 keypoints (T, 21, 3) [m]."""
    wrist_pos: FloatArray
    """Wrist (MANO root) position (T, 3) [m]."""
    wrist_quat: FloatArray
    """Wrist orientation (T, 4), w, x, y, z; its frame is described in `human.skeleton`."""

    def frames(self, index: slice | npt.NDArray[np.int64]) -> HandTrack:
        return HandTrack(self.side, self.joints[index], self.wrist_pos[index], self.wrist_quat[index])


@dataclasses.dataclass
class HumanDemo:
    """A human hand-object demonstration: 1 or 2 hands, the object trajectory and where it came from."""

    hands: tuple[HandTrack, ...]
    obj_pos: FloatArray
    """Object frame origin (T, 3) [m]."""
    obj_quat: FloatArray
    """Object orientation (T, 4), w, x, y, z; mesh vertices are in this frame."""
    obj: ObjectGeometry
    fps: float
    """Frame rate [Hz]."""
    table_pos: FloatArray = dataclasses.field(default_factory=lambda: np.zeros(3))
    """A point on the table top (3,) [m]; its z is the table height."""
    table_quat: FloatArray = dataclasses.field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    source: str = ""
    """Provenance: dataset and sequence, or generator and seed."""
    meta: dict[str, Any] = dataclasses.field(default_factory=dict)
    """Free-form JSON-able provenance details (synthetic task, grasping fingers, crop, ...)."""
    path: Path | None = None
    """The file this demo was loaded from (its folder is on the mesh search path)."""
    obj_angle: FloatArray | None = None
    """The joint angle of an articulated object (T,) [rad] (`obj.joint`: a lid's opening); None for a rigid one."""

    def __post_init__(self) -> None:
        check_structure(self)

    @property
    def num_frames(self) -> int:
        return int(self.obj_pos.shape[0])

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return (self.num_frames - 1) / self.fps

    @property
    def sides(self) -> tuple[Side, ...]:
        return tuple(h.side for h in self.hands)

    def hand(self, side: Side) -> HandTrack:
        for h in self.hands:
            if h.side == side:
                return h
        raise DemoError(f"demo has no {side} hand; it has: {', '.join(self.sides)}")

    def shape(self, object_dirs: Sequence[Path | str] = ()) -> ObjectShape:
        """The object's resolved geometry (mesh files found through the search path)."""
        demo_dir = self.path.parent if self.path is not None else None
        return ObjectShape.resolve(self.obj, search_dirs(object_dirs, demo_dir))

    def frames(self, index: slice | npt.NDArray[np.int64], **meta: Any) -> HumanDemo:
        """A demo of the selected frames (same object and fps); `meta` entries are added."""
        return dataclasses.replace(
            self,
            hands=tuple(h.frames(index) for h in self.hands),
            obj_pos=self.obj_pos[index],
            obj_quat=self.obj_quat[index],
            obj_angle=None if self.obj_angle is None else self.obj_angle[index],
            meta={**self.meta, **meta},
        )

    def save(self, path: Path | str) -> Path:
        """Write the demo as `.npz`, atomically (a temporary file renamed into place)."""
        path = Path(path)
        arrays: dict[str, Any] = {
            "obj_pos": self.obj_pos.astype(np.float32),
            "obj_quat": self.obj_quat.astype(np.float32),
            "obj_name": np.array(self.obj.name),
            "obj_geometry": np.array(self.obj.to_json()),
            "table_pos": self.table_pos.astype(np.float32),
            "table_quat": self.table_quat.astype(np.float32),
            "fps": np.array(self.fps, dtype=np.float32),
            "source": np.array(self.source),
            "meta": np.array(json.dumps(self.meta)),
            "format_version": np.array(FORMAT_VERSION),
        }
        if self.obj_angle is not None:
            arrays["obj_angle"] = self.obj_angle.astype(np.float32)
        single = len(self.hands) == 1  # GRAB's keys for one hand, `<side>_` keys for two
        if single:
            arrays["side"] = np.array(self.hands[0].side)
        else:
            arrays["hands"] = np.array(self.sides)
        for h in self.hands:
            for key in ("joints", "wrist_pos", "wrist_quat"):
                arrays[key if single else f"{h.side}_{key}"] = getattr(h, key).astype(np.float32)
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        return atomic_write(path, buf.getvalue())


def load_demo(path: Path | str) -> HumanDemo:
    """Read a demo `.npz` (UniBYD's layout or GRAB's); structural problems raise `DemoError`."""
    path = Path(path)
    if not path.is_file():
        raise DemoError(f"demo file {path} does not exist")
    try:
        data = dict(np.load(path, allow_pickle=False))
    except (OSError, ValueError) as err:
        raise DemoError(f"demo file {path} is not a readable .npz file: {err}") from err

    def need(key: str) -> np.ndarray:
        if key not in data:
            raise DemoError(f"demo file {path} has no '{key}' array; keys: {', '.join(sorted(data))}")
        return data[key]

    if "hands" in data:
        sides = [str(s) for s in data["hands"]]
        hands = tuple(
            HandTrack(
                _side(s, path), _f64(need(f"{s}_joints")), _f64(need(f"{s}_wrist_pos")), _f64(need(f"{s}_wrist_quat"))
            )
            for s in sides
        )
    else:
        side = _side(str(data.get("side", "right")), path)
        hands = (HandTrack(side, _f64(need("joints")), _f64(need("wrist_pos")), _f64(need("wrist_quat"))),)
    if "obj_geometry" in data:
        obj = ObjectGeometry.from_json(str(data["obj_geometry"]))
    else:
        obj = ObjectGeometry(name=str(need("obj_name")))
    meta = json.loads(str(data["meta"])) if "meta" in data else {}
    return HumanDemo(
        hands=hands,
        obj_pos=_f64(need("obj_pos")),
        obj_quat=_f64(need("obj_quat")),
        obj=obj,
        fps=float(need("fps")),
        table_pos=_f64(data.get("table_pos", np.zeros(3))),
        table_quat=_f64(data.get("table_quat", np.array([1.0, 0.0, 0.0, 0.0]))),
        source=str(data.get("source", "")),
        meta=meta,
        path=path,
        obj_angle=_f64(data["obj_angle"]) if "obj_angle" in data else None,
    )


def check_structure(demo: HumanDemo) -> None:
    """Shapes, sides and finiteness; raises `DemoError` naming the array and frames at fault."""
    t = demo.obj_pos.shape[0] if demo.obj_pos.ndim == 2 else -1
    expected: dict[str, tuple[int, ...]] = {"obj_pos": (t, 3), "obj_quat": (t, 4)}
    arrays: dict[str, np.ndarray] = {"obj_pos": demo.obj_pos, "obj_quat": demo.obj_quat}
    if (demo.obj_angle is None) != (demo.obj.joint is None):
        has = "has no" if demo.obj_angle is None else "has an"
        what = "an articulated" if demo.obj.joint is not None else "a rigid"
        raise DemoError(
            f"the demo {has} obj_angle (joint angle per frame) but its object {demo.obj.name!r} is {what} one"
        )
    if demo.obj_angle is not None:
        arrays["obj_angle"] = demo.obj_angle
        expected["obj_angle"] = (t,)
    if not 1 <= len(demo.hands) <= 2:
        raise DemoError(f"a demo has one or two hands, not {len(demo.hands)}")
    if len(set(demo.sides)) != len(demo.sides):
        raise DemoError(f"two hands with the same side: {demo.sides}")
    for h in demo.hands:
        for key, shape in (("joints", (t, 21, 3)), ("wrist_pos", (t, 3)), ("wrist_quat", (t, 4))):
            arrays[f"{h.side} {key}"] = getattr(h, key)
            expected[f"{h.side} {key}"] = shape
    for key, arr in arrays.items():
        if arr.shape != expected[key] or t < 2:
            want = "(T, " + ", ".join(str(s) for s in expected[key][1:]) + ") with T >= 2"
            raise DemoError(f"{key} has shape {arr.shape}; expected {want} (T = {t} from obj_pos)")
        bad = ~np.isfinite(arr).reshape(t, -1).all(axis=1)
        if bad.any():
            frames = np.flatnonzero(bad)
            raise DemoError(f"{key} has NaN or inf values in {len(frames)} frames (first: {frames[:5].tolist()})")
    if demo.table_pos.shape != (3,) or demo.table_quat.shape != (4,):
        raise DemoError(
            f"table_pos/table_quat have shapes {demo.table_pos.shape}/{demo.table_quat.shape}; expected (3,)/(4,)"
        )
    if not (np.isfinite(demo.fps) and demo.fps > 0):
        raise DemoError(f"fps must be a positive number, got {demo.fps}")


def _side(value: str, path: Path) -> Side:
    if value not in SIDES:
        raise DemoError(f"demo file {path}: side {value!r} is not one of {SIDES}")
    return value  # type: ignore[return-value]


def _f64(arr: np.ndarray) -> FloatArray:
    return np.asarray(arr, dtype=np.float64)
