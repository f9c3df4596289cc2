"""Which frame rate ARCTIC's files have: its hands' speeds read at candidate rates beside GRAB's at
its known 120 Hz. Prints figures; asserts nothing.

The source states no rate. Wrist speeds [m/s] (median, 95th and 99.5th percentile of each sequence's
frame-to-frame speed, then the median over sequences), placeholder frames left out; GRAB's include
its approach and retreat, ARCTIC's hands start near the object, so ARCTIC's should not be faster.
Run: `python benchmarks/arctic_fps.py [--rates 30 60 120]`.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

from unibyd.human.convert.arctic import PLACEHOLDER_RADIUS


def _shared() -> Path | None:
    env = os.environ.get("UNIBYD_SHARED")
    path = Path(env) if env else Path(__file__).resolve().parents[2] / "shared"
    return path if (path / "data").is_dir() else None


def speeds(wrists: list[np.ndarray], fps: float) -> np.ndarray:
    """Median over sequences of (p50, p95, p99.5) wrist speed [m/s], positions (T, 3) [m] at `fps`."""
    rows = [np.percentile(np.linalg.norm(np.diff(w, axis=0), axis=1) * fps, [50, 95, 99.5]) for w in wrists]
    return np.median(rows, axis=0)


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--rates", type=float, nargs="+", default=[30.0, 60.0, 120.0])
    args = parser.parse_args()
    shared = _shared()
    if shared is None:
        print("no ../shared data (set UNIBYD_SHARED)")
        return
    grab = [np.load(p)["joints"][:, 0].astype(float) for p in sorted((shared / "data" / "grab_s1").glob("*.npz"))]
    print(f"GRAB (120 Hz), {len(grab)} sequences: wrist speed p50 / p95 / p99.5 = {speeds(grab, 120.0).round(2)} m/s")
    arctic = []
    for p in sorted((shared / "data" / "arctic" / "mano_double" / "ee").glob("*/*_[rl].npy")):
        w = np.load(p)[:, 0]
        arctic.append(w[np.linalg.norm(w, axis=1) > PLACEHOLDER_RADIUS])
    for fps in args.rates:
        print(f"ARCTIC read at {fps:5.0f} Hz, {len(arctic)} hands: wrist speed = {speeds(arctic, fps).round(2)} m/s")


if __name__ == "__main__":
    main()
