"""What the human-demonstration checks measure on the real GRAB files, and how well they separate
good data from corrupted copies. Prints figures; asserts nothing.

For every sequence of `../shared/data/grab_s1` (or `$UNIBYD_SHARED`): the spread of each bone's
length, the palm's rigidity in the wrist frame, the fastest keypoint and object frame-to-frame
speeds, the contact analysis (window, impossible segments; by action), the validation result, and
the validation of a copy with obj_quat stored x, y, z, w (is the swap caught?), with timings.
Also the synthetic tasks: generation time and validation.
Run: `python benchmarks/human_grab_stats.py [--limit N] [--no-scramble]`.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import os
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from unibyd.human.demo import load_demo
from unibyd.human.rotations import rotation, to_local
from unibyd.human.segment import analyse_contacts
from unibyd.human.skeleton import PALM_KEYPOINTS, TIP_BONES, bone_lengths
from unibyd.human.synth import TASKS, synthesize
from unibyd.human.validate import validate_demo


def _shared() -> Path | None:
    env = os.environ.get("UNIBYD_SHARED")
    path = Path(env) if env else Path(__file__).resolve().parents[2] / "shared"
    return path if (path / "data" / "grab_s1").is_dir() else None


def grab_stats(shared: Path, limit: int | None, scramble: bool) -> None:
    files = sorted((shared / "data" / "grab_s1").glob("*.npz"))[:limit]
    dirs = [shared / "assets" / "objects"]
    rows = []
    by_action: dict[str, list[int]] = collections.defaultdict(lambda: [0, 0])
    t_analysis = t_validate = 0.0
    frames = 0
    for path in tqdm(files, desc="GRAB sequences", unit="file"):
        demo = load_demo(path)
        hand = demo.hands[0]
        frames += demo.num_frames
        lengths = bone_lengths(hand.joints)
        spread = np.ptp(lengths, axis=0)
        joint_bones = [b for b in range(20) if b not in TIP_BONES]
        palm = to_local(hand.joints[:, list(PALM_KEYPOINTS)], hand.wrist_pos, hand.wrist_quat)
        rigid = float(palm.std(axis=0).max())
        kp_speed = float(np.linalg.norm(np.diff(hand.joints, axis=0), axis=-1).max() * demo.fps)
        obj_speed = float(np.linalg.norm(np.diff(demo.obj_pos, axis=0), axis=1).max() * demo.fps)
        r = rotation(demo.obj_quat)
        ang = float((r[1:] * r[:-1].inv()).magnitude().max() * demo.fps)
        t0 = time.perf_counter()
        shape = demo.shape(dirs)
        ana = analyse_contacts(demo, shape)
        t_analysis += time.perf_counter() - t0
        t0 = time.perf_counter()
        problems, _ = validate_demo(demo, dirs)
        t_validate += time.perf_counter() - t0
        errors = [p.code for p in problems if p.severity == "error"]
        caught = None
        if scramble:
            bad = dataclasses.replace(demo, obj_quat=demo.obj_quat[:, [1, 2, 3, 0]])
            caught = "quat_order" in [p.code for p in validate_demo(bad, dirs)[0]]
        action = path.stem.split("_")[1]
        by_action[action][0] += 1
        by_action[action][1] += bool(ana.impossible)
        rows.append(
            dict(
                name=path.stem,
                joint_spread=float(spread[joint_bones].max()),
                tip_spread=float(spread[list(TIP_BONES[:-1])].max()),
                little_spread=float(spread[TIP_BONES[-1]]),
                palm=rigid,
                kp_speed=kp_speed,
                obj_speed=obj_speed,
                ang=ang,
                window=ana.window,
                errors=errors,
                caught=caught,
            )
        )

    def worst(key: str) -> tuple[float, str]:
        row = max(rows, key=lambda r: r[key])
        return row[key], row["name"]

    print(f"\nGRAB s1: {len(rows)} sequences, {frames} frames")
    for key, label, scale, unit in [
        ("joint_spread", "joint-to-joint bone length spread", 1e3, "mm"),
        ("tip_spread", "thumb..ring tip bone spread", 1e3, "mm"),
        ("little_spread", "little tip bone spread", 1e3, "mm"),
        ("palm", "palm keypoint std in the wrist frame", 1e3, "mm"),
        ("kp_speed", "fastest keypoint (frame to frame)", 1, "m/s"),
        ("obj_speed", "fastest object (frame to frame)", 1, "m/s"),
        ("ang", "fastest object rotation (frame to frame)", 1, "rad/s"),
    ]:
        value, name = worst(key)
        print(f"  {label:42s} max {value * scale:8.2f} {unit:5s} ({name})")
    no_window = [r["name"] for r in rows if r["window"] is None]
    invalid = [(r["name"], r["errors"]) for r in rows if r["errors"]]
    print(f"  sequences with no manipulation window: {len(no_window)} {no_window}")
    print(f"  sequences failing validation: {len(invalid)} {invalid}")
    print("  sequences with impossible segments, by action:")
    for action, (n, k) in sorted(by_action.items(), key=lambda kv: -kv[1][1]):
        print(f"    {action:12s} {k:3d} / {n}")
    if scramble:
        caught = [r for r in rows if r["caught"]]
        missed = [r["name"] for r in rows if not r["caught"]]
        print(f"  obj_quat stored x, y, z, w caught in {len(caught)} / {len(rows)}; missed: {missed}")
    per_frame = 1e3 / frames
    print(f"  time: contact analysis {t_analysis * per_frame:.3f} ms/frame", end="")
    print(f", validation {t_validate * per_frame:.3f} ms/frame")


def synth_stats() -> None:
    print("\nsynthetic tasks (seed 0):")
    print(f"  {'task':16s} {'frames':>6s} {'gen [s]':>8s}  problems  window")
    for name in TASKS:
        t0 = time.perf_counter()
        demo = synthesize(name, seed=0)
        gen = time.perf_counter() - t0
        problems, ana = validate_demo(demo)
        window = ana.window if ana else None
        print(f"  {name:16s} {demo.num_frames:6d} {gen:8.2f}  {len(problems):8d}  {window}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--limit", type=int, default=None, help="only the first N sequences")
    parser.add_argument("--no-scramble", action="store_true", help="skip the swapped-quaternion copies")
    args = parser.parse_args()
    shared = _shared()
    if shared is None:
        print("no GRAB data (../shared/data/grab_s1 or $UNIBYD_SHARED): only the synthetic tasks")
    else:
        grab_stats(shared, args.limit, not args.no_scramble)
    synth_stats()


if __name__ == "__main__":
    main()
