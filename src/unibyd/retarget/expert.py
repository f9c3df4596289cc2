"""`ExpertTrajectory`: a demonstration retargeted to one or two robot hands, at the control rate.

Saved as one `.npz` (atomic): per hand `<side>/<field>` arrays, the object arrays, `t`, and a JSON
`meta` (hands, mapping, scale, settings, errors, cache key). Quaternions are w, x, y, z.
"""

from __future__ import annotations

import dataclasses
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from unibyd.errors import UniBYDError
from unibyd.fileio import atomic_write

FORMAT = "unibyd-expert-1"


class ExpertError(UniBYDError, ValueError):
    """An expert trajectory file is missing, malformed or of another version."""


@dataclasses.dataclass
class ExpertHand:
    """One hand of an expert trajectory; arrays are per control step (T, ...)."""

    side: str
    hand: str  # hand name (HandModel.name)
    source: str  # what `load_hand` was given
    wrist_pos: np.ndarray  # (T, 3) root body position [m]
    wrist_quat: np.ndarray  # (T, 4) root body orientation (w, x, y, z)
    qpos: np.ndarray  # (T, nq) the hand model's qpos: 6 wrist joints, then finger joints
    ctrl: np.ndarray  # (T, nu) actuator targets that hold `qpos` (the joint targets)
    fingertips: np.ndarray  # (T, F, 3) robot fingertip positions [m], `fingertip_roles` order
    human_tips: np.ndarray  # (T, F, 3) the human fingertip (or virtual fingertip) each robot tip follows
    contacts: np.ndarray  # (T, F) bool: the human finger(s) a robot finger follows touch the object
    tip_distance: np.ndarray  # (T, F) signed robot fingertip-object distance [m]
    fingertip_roles: tuple[str, ...] = ()


@dataclasses.dataclass
class ExpertTrajectory:
    fps: float
    t: np.ndarray  # (T,) [s] from the start of the (cropped) demo
    hands: tuple[ExpertHand, ...]
    obj_pos: np.ndarray  # (T, 3)
    obj_quat: np.ndarray  # (T, 4)
    obj_linvel: np.ndarray  # (T, 3) [m/s]
    obj_angvel: np.ndarray  # (T, 3) [rad/s], world frame
    meta: dict[str, Any] = dataclasses.field(default_factory=dict)
    obj_angle: np.ndarray | None = None  # (T,) [rad] an articulated object's joint angle; None for a rigid one

    @property
    def num_steps(self) -> int:
        return len(self.t)

    def hand(self, side: str) -> ExpertHand:
        for h in self.hands:
            if h.side == side:
                return h
        raise KeyError(f"no {side} hand in this expert; it has {[h.side for h in self.hands]}")

    def save(self, path: Path | str) -> Path:
        arrays: dict[str, np.ndarray] = {
            "t": self.t, "obj_pos": self.obj_pos, "obj_quat": self.obj_quat,
            "obj_linvel": self.obj_linvel, "obj_angvel": self.obj_angvel,
        }  # fmt: skip
        if self.obj_angle is not None:
            arrays["obj_angle"] = self.obj_angle
        hands = []
        for h in self.hands:
            for f in dataclasses.fields(ExpertHand):
                value = getattr(h, f.name)
                if isinstance(value, np.ndarray):
                    arrays[f"{h.side}/{f.name}"] = value
            hands.append(
                {"side": h.side, "hand": h.hand, "source": h.source, "fingertip_roles": list(h.fingertip_roles)}
            )
        meta = {"format": FORMAT, "fps": self.fps, "hands": hands, **self.meta}
        arrays["meta"] = np.array(json.dumps(meta))
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]
        return atomic_write(path, buf.getvalue())


def load_expert(path: Path | str) -> ExpertTrajectory:
    """Read an expert trajectory written by `ExpertTrajectory.save`."""
    path = Path(path)
    if not path.exists():
        raise ExpertError(f"{path}: no such expert trajectory")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError) as e:
        raise ExpertError(f"{path}: not an expert trajectory ({e})") from None
    if "meta" not in data:
        raise ExpertError(f"{path}: no 'meta' entry; not written by UniBYD")
    meta = json.loads(str(data["meta"]))
    if meta.get("format") is None:
        raise ExpertError(f"{path}: not an expert trajectory written by UniBYD (no format tag; a demonstration?)")
    if meta.get("format") != FORMAT:
        raise ExpertError(f"{path}: expert format {meta.get('format')!r}, this version reads {FORMAT!r}")
    hands = []
    for info in meta.pop("hands"):
        side = info["side"]
        fields = {
            f.name: data[f"{side}/{f.name}"] for f in dataclasses.fields(ExpertHand) if f"{side}/{f.name}" in data
        }
        hands.append(
            ExpertHand(
                side=side,
                hand=info["hand"],
                source=info["source"],
                fingertip_roles=tuple(info["fingertip_roles"]),
                **fields,
            )
        )
    fps = float(meta.pop("fps"))
    meta.pop("format")
    return ExpertTrajectory(
        fps, data["t"], tuple(hands), data["obj_pos"], data["obj_quat"], data["obj_linvel"], data["obj_angvel"], meta,
        data.get("obj_angle"),
    )  # fmt: skip
