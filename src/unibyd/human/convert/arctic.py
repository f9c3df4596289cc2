"""ARCTIC two-hand demonstrations (the layout ArtiGrasp publishes) -> UniBYD demo files.

Read from `SRC` (see `docs/human.md`, "ARCTIC"):

    mano_double/ee/<subject>/<seq>_{r,l,min}.npy   keypoints (T, 21, 3) [m]; the object's lowest point (T, 3)
    mano_double/<subject>/<seq>.mano.npy           {right, left}: rot (T, 3) = MANO global orientation, ...
    arctic/<object>/<subject>/<seq>.object.npy     (T, 7): angle [rad], axis-angle (3), translation (3) [mm]
    arctic/<object>/<object>.urdf                  the two parts on a revolute joint

What the conversion does, and why:
- keypoints from ARCTIC's (SMPL-X's) joint order to MANO's (`ARCTIC_TO_MANO`);
- the wrist orientation from MANO's global orientation, turned into UniBYD's wrist frame by a fixed
  rotation per side (`MANO_TO_WRIST`; MANO's own frame has the fingers along -x for a right hand);
- the object's translation from mm to m; its articulation angle kept as `obj_angle`;
- placeholder frames (a zero-parameter hand near the world origin, 5-33 at a sequence's start or end)
  cut: a frame is kept when both wrists are farther than `PLACEHOLDER_RADIUS` from the origin;
- the table top at the object's lowest point (`_min.npy`) in the first kept frame, where every sequence's
  object rests on the table (0.9496-0.954 m over the 71); later the lowest point goes as far as 5.7 cm
  below that (s1/box_grab_01: the box held beyond the table's edge), so the lowest over time is not it;
- `ARCTIC_FPS`: the source states no rate; see its docstring for how 30 Hz was checked.

A sequence without an object track (`scissors_*`) is reported and skipped.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from unibyd.errors import DemoError
from unibyd.fileio import atomic_write
from unibyd.human.demo import HandTrack, HumanDemo, Side
from unibyd.human.object_urdf import read_object_urdf
from unibyd.human.objects import ObjectShape
from unibyd.human.rotations import quat_wxyz

FloatArray = npt.NDArray[np.float64]

ARCTIC_TO_MANO = (0, 13, 14, 15, 16, 1, 2, 3, 17, 4, 5, 6, 18, 10, 11, 12, 19, 7, 8, 9, 20)
"""`mano = arctic[:, ARCTIC_TO_MANO]`: ARCTIC's order is wrist, index 1-3, middle 1-3, little 1-3, ring
1-3, thumb 1-3, then the tips thumb, index, middle, ring, little."""
MANO_TO_WRIST: dict[Side, FloatArray] = {
    "right": np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
    "left": np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]),
}
"""`R(wrist_quat) = R(rot) @ MANO_TO_WRIST[side]`: the columns are UniBYD's wrist axes (x out of the palm,
y toward the thumb for a right hand, z toward the fingers; `human.skeleton`) in MANO's frame. Fitted to
the palm keypoints of both subjects, these signed permutations are within 2.3 degrees of the best
rotation (`tests/human/test_arctic.py`)."""
ARCTIC_FPS = 30.0
"""Frame rate [Hz]. Not stated by the source. 30 Hz is ARCTIC's image rate, and the wrist speeds agree
(`benchmarks/arctic_fps.py`, both hands of the 71 sequences): read at 30 Hz, the median wrist speed is
0.12 m/s and its 99.5th percentile 1.3 m/s, against 0.23 and 1.7 m/s in GRAB (120 Hz, approach and
retreat included); read at 60 Hz, ARCTIC's hands would peak at 2.6 m/s, 1.5 times GRAB's fastest reaches."""
PLACEHOLDER_RADIUS = 0.3
"""A wrist closer than this to the world origin [m] is a placeholder frame (they sit near (±0.08, 0, 0); the
recorded hands are over a table more than 1 m away)."""
LIMIT_MARGIN = 0.05
"""Where a sequence's angle passes its URDF's joint limits (ketchup, phone: by up to 0.68 rad), the demo's
joint takes the sequence's range widened by this [rad]; the report keeps both."""
SIDE_SUFFIX: dict[Side, str] = {"right": "r", "left": "l"}


@dataclasses.dataclass(frozen=True)
class ArcticSequence:
    """One sequence of the layout: its subject, name and files."""

    root: Path
    subject: str
    name: str

    @property
    def object(self) -> str:
        return self.name.split("_")[0]

    @property
    def action(self) -> str:
        """`grab` (the object moved around) or `use` (articulated)."""
        parts = self.name.split("_")
        return parts[1] if len(parts) > 1 else ""

    def keypoints(self, side: Side) -> Path:
        return self.root / "mano_double" / "ee" / self.subject / f"{self.name}_{SIDE_SUFFIX[side]}.npy"

    @property
    def lowest(self) -> Path:
        return self.root / "mano_double" / "ee" / self.subject / f"{self.name}_min.npy"

    @property
    def mano(self) -> Path:
        return self.root / "mano_double" / self.subject / f"{self.name}.mano.npy"

    @property
    def object_track(self) -> Path:
        return self.root / "arctic" / self.object / self.subject / f"{self.name}.object.npy"

    @property
    def urdf(self) -> Path:
        return self.root / "arctic" / self.object / f"{self.object}.urdf"

    @property
    def label(self) -> str:
        return f"{self.subject}/{self.name}"


def find_sequences(root: Path | str, only: Sequence[str] = ()) -> list[ArcticSequence]:
    """The sequences in an ARCTIC folder (those whose `subject/name` contains one of `only`, if given)."""
    root = Path(root)
    if not (root / "mano_double").is_dir():
        raise DemoError(
            f"{root} is not an ARCTIC folder in ArtiGrasp's layout: expected mano_double/ (and arctic/) in it"
        )
    seqs = [
        ArcticSequence(root, p.parent.name, p.name.removesuffix(".mano.npy"))
        for p in sorted((root / "mano_double").glob("*/*.mano.npy"))
    ]
    if only:
        seqs = [s for s in seqs if any(o in s.label for o in only)]
    if not seqs:
        raise DemoError(f"no ARCTIC sequences in {root}" + (f" matching {', '.join(only)}" if only else ""))
    return seqs


def load_sequence(seq: ArcticSequence, fps: float = ARCTIC_FPS) -> tuple[HumanDemo, dict[str, Any]]:
    """The sequence as a two-hand demo (placeholder frames cut) and a report of what was done.

    Raises `DemoError` for a sequence without an object track or with a missing or malformed file.
    """
    if not seq.object_track.is_file():
        raise DemoError(
            f"ARCTIC {seq.label}: no object track ({seq.object_track} is missing); ARCTIC's {seq.object} sequences "
            "have hands only, so there is nothing to manipulate"
        )
    if not seq.urdf.is_file():
        raise DemoError(f"ARCTIC {seq.label}: the object's URDF {seq.urdf} is missing")
    mano = _load(seq.mano, seq, allow_pickle=True).item()
    joints = {side: _load(seq.keypoints(side), seq)[:, list(ARCTIC_TO_MANO)] for side in ("right", "left")}
    track = _load(seq.object_track, seq).astype(np.float64)
    lowest = _load(seq.lowest, seq)
    t = len(track)
    for side, j in joints.items():
        rot = np.asarray(mano[side]["rot"])
        if j.shape != (t, 21, 3) or rot.shape != (t, 3):
            raise DemoError(f"ARCTIC {seq.label}: {side} keypoints {j.shape} / rot {rot.shape} do not match {t} frames")
    if track.shape != (t, 7) or lowest.shape != (t, 3):
        raise DemoError(
            f"ARCTIC {seq.label}: object track {track.shape} / lowest point {lowest.shape}; expected (T, 7)"
        )
    real = np.logical_and.reduce([np.linalg.norm(j[:, 0], axis=1) > PLACEHOLDER_RADIUS for j in joints.values()])
    start, end = _longest_run(real)
    if end - start < 2:
        raise DemoError(f"ARCTIC {seq.label}: every frame is a placeholder (a wrist near the world origin)")
    keep = slice(start, end)
    hands = tuple(
        HandTrack(
            side,
            joints[side][keep].astype(np.float64),
            joints[side][keep, 0].astype(np.float64),
            quat_wxyz(
                Rotation.from_matrix(Rotation.from_rotvec(mano[side]["rot"][keep]).as_matrix() @ MANO_TO_WRIST[side])
            ),
        )
        for side in ("right", "left")
    )
    obj = read_object_urdf(seq.urdf, name=seq.object)
    assert obj.joint is not None
    urdf_limits = [obj.joint.lower, obj.joint.upper]
    angle = track[keep, 0]
    lower, upper = obj.joint.lower, obj.joint.upper
    if angle.min() < lower:  # the human went past the URDF's limits: follow the human
        lower = float(angle.min()) - LIMIT_MARGIN
    if angle.max() > upper:
        upper = float(angle.max()) + LIMIT_MARGIN
    obj = dataclasses.replace(obj, joint=dataclasses.replace(obj.joint, lower=lower, upper=upper))
    table_z = float(lowest[start, 2])
    obj_pos = track[keep, 4:7] / 1000.0
    demo = HumanDemo(
        hands=hands,
        obj_pos=obj_pos,
        obj_quat=quat_wxyz(Rotation.from_rotvec(track[keep, 1:4])),
        obj=obj,
        fps=fps,
        table_pos=np.array([obj_pos[0, 0], obj_pos[0, 1], table_z]),
        source=f"ARCTIC (ArtiGrasp layout) {seq.label}",
        meta={"dataset": "arctic", "subject": seq.subject, "sequence": seq.name, "action": seq.action},
        obj_angle=track[keep, 0],
    )
    joint = obj.joint
    assert joint is not None
    report = {
        "sequence": seq.label,
        "object": seq.object,
        "action": seq.action,
        "frames_raw": t,
        "frames": end - start,
        "placeholders_cut": {"start": start, "end": t - end},
        "real_frames_dropped": int(real.sum()) - (end - start),
        "angle_range_rad": [round(float(angle.min()), 3), round(float(angle.max()), 3)],
        "urdf_limits_rad": urdf_limits,
        "beyond_urdf_limits_rad": round(float(max(angle.max() - urdf_limits[1], urdf_limits[0] - angle.min(), 0.0)), 3),
        "joint_limits_rad": [round(joint.lower, 4), round(joint.upper, 4)],
        "table_z": round(table_z, 4),
    }
    lo, hi = table_footprint(demo, ObjectShape.resolve(obj, [seq.urdf.parent.parent]))
    demo.table_pos = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, table_z])
    demo.meta["table_half_extents"] = [float(hi[0] - lo[0]) / 2, float(hi[1] - lo[1]) / 2, 0.0]
    report["table_xy_m"] = [[round(float(v), 3) for v in lo], [round(float(v), 3) for v in hi]]
    demo.meta["conversion"] = report
    return demo, report


def table_footprint(
    demo: HumanDemo, shape: ObjectShape, reach: tuple[float, float] = (0.6, 0.45), below: float = 0.01
) -> tuple[FloatArray, FloatArray]:
    """The table's extent in x, y [m] as (low (2,), high (2,)): from the object's footprint at frame 0 out
    to `reach` (half extents, as `sim.table.DEFAULT_HALF`) at most, each side stopped where a hand
    keypoint goes `below` [m] under the table top: the table is not there (ARCTIC's hands hang past
    its front edge a few cm from the object, and a table under them would push the robot's fingers into
    the object). Keypoints over the object's own footprint do not cut it (the object stood there)."""
    from unibyd.human.articulation import posed_surface_points
    from unibyd.human.rotations import to_world

    angle = np.zeros(1) if demo.obj_angle is None else demo.obj_angle[:1]
    pts = posed_surface_points(shape, angle, hull=True)[0]
    pts = to_world(pts, demo.obj_pos[:1], demo.obj_quat[:1])[0]
    f_lo, f_hi = pts[:, :2].min(axis=0), pts[:, :2].max(axis=0)
    centre = (f_lo + f_hi) / 2
    lo, hi = centre - np.asarray(reach), centre + np.asarray(reach)
    kp = np.concatenate([h.joints.reshape(-1, 3) for h in demo.hands])
    low = kp[kp[:, 2] < demo.table_pos[2] - below, :2]
    low = low[~((low >= f_lo) & (low <= f_hi)).all(axis=1)]
    for p in low[np.argsort(np.abs(low - centre).max(axis=1))]:  # nearest first
        if not ((p > lo) & (p < hi)).all():
            continue  # already off the table
        # cut the side it is nearest to, of those it lies beyond the footprint on
        cuts = [(hi[k] - p[k], k, True) for k in range(2) if p[k] > f_hi[k]]
        cuts += [(p[k] - lo[k], k, False) for k in range(2) if p[k] < f_lo[k]]
        _, k, upper = min(cuts)
        if upper:
            hi[k] = p[k]
        else:
            lo[k] = p[k]
    return lo, hi


def convert_arctic(
    source: Path | str,
    out_dir: Path | str,
    only: Sequence[str] = (),
    fps: float = ARCTIC_FPS,
    progress: bool = True,
    decompose: bool | None = None,
) -> list[dict[str, Any]]:
    """Convert the sequences of `source` into `out_dir/<subject>_<seq>.npz`, copy each object's meshes
    into `out_dir/<object>/` (where the demos find them) and write `out_dir/arctic_report.json`: one
    entry per sequence, `"file"` for those written, `"skipped"` with the reason for the others.

    `decompose` (default: when the `coacd` extra is installed) gives each part convex collision pieces
    (`human.decompose`, cached); without them MuJoCo collides each part's convex hull."""
    from tqdm import tqdm

    from unibyd.human.decompose import coacd_available

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    decompose = coacd_available() if decompose is None else decompose
    pieces: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {}
    rows: list[dict[str, Any]] = []
    for seq in tqdm(find_sequences(source, only), desc="ARCTIC", unit="seq", disable=not progress):
        try:
            demo, report = load_sequence(seq, fps)
        except DemoError as err:
            rows.append({"sequence": seq.label, "object": seq.object, "skipped": str(err)})
            continue
        _copy_meshes(seq, demo, out)
        if decompose:
            if seq.object not in pieces:
                pieces[seq.object] = _decompose(demo, out / seq.object)
            demo = _with_pieces(demo, *pieces[seq.object])
        report["collision_pieces"] = [len(demo.obj.collision), len(demo.obj.joint.collision) if demo.obj.joint else 0]
        report["file"] = str(demo.save(out / f"{seq.subject}_{seq.name}.npz"))
        rows.append(report)
    atomic_write(out / "arctic_report.json", json.dumps(rows, indent=2).encode())
    return rows


def _copy_meshes(seq: ArcticSequence, demo: HumanDemo, out: Path) -> None:
    folder = out / seq.object
    folder.mkdir(exist_ok=True)
    joint = demo.obj.joint
    files = [demo.obj.mesh, *demo.obj.collision] + ([joint.mesh, *joint.collision] if joint else [])
    for file in files:
        if file and not (folder / file).is_file():
            shutil.copyfile(seq.urdf.parent / file, folder / file)


def _decompose(demo: HumanDemo, folder: Path) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Convex pieces of the base and of the moving part (file names in `folder`)."""
    from unibyd.human.decompose import convex_pieces

    joint = demo.obj.joint
    assert demo.obj.mesh is not None and joint is not None
    return tuple(convex_pieces(folder / demo.obj.mesh, folder)), tuple(convex_pieces(folder / joint.mesh, folder))


def _with_pieces(demo: HumanDemo, base: tuple[str, ...], moving: tuple[str, ...]) -> HumanDemo:
    joint = demo.obj.joint
    assert joint is not None
    obj = dataclasses.replace(demo.obj, collision=base, joint=dataclasses.replace(joint, collision=moving))
    return dataclasses.replace(demo, obj=obj)


def _load(path: Path, seq: ArcticSequence, allow_pickle: bool = False) -> np.ndarray:
    if not path.is_file():
        raise DemoError(f"ARCTIC {seq.label}: {path} is missing")
    try:
        return np.load(path, allow_pickle=allow_pickle)
    except (OSError, ValueError) as err:
        raise DemoError(f"ARCTIC {seq.label}: {path} is not a readable .npy file: {err}") from err


def _longest_run(mask: npt.NDArray[np.bool_]) -> tuple[int, int]:
    """[start, end) of the longest run of True in `mask` ((0, 0) when none)."""
    best, start = (0, 0), None
    for k, v in enumerate([*mask.tolist(), False]):
        if v and start is None:
            start = k
        elif not v and start is not None:
            if k - start > best[1] - best[0]:
                best = (start, k)
            start = None
    return best
