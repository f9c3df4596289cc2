"""End-to-end retargeting against dex-retargeting, in one run: what a user runs, not the IK alone.

For each GRAB sequence and hand (default: `cubesmall_lift` on the Shadow, the Allegro and the
Inspire), alternating in rounds so that both see the same machine state:
  - `ours`: `unibyd retarget --demo SEQ --hand URDF --fps 30 --no-cache --json` as a user types it
    (set-up, the mapping loop, the IK, the repair, the checks: the command's own `frames_per_s`,
    first solve included; `wall` adds the process start, imports and the hand's load);
  - `ours, torch threads`: the same with `--retarget-threads 0` (torch's default, one per core: the
    behaviour before `retarget.pipeline.SOLVE_THREADS`);
  - `peer`: `../shared/tools/peer_dexretarget.py` (dex-retargeting 0.5.0 `position` mode, every 4th
    frame of the whole sequence) under the Python given by `--peer-python`.
Prints frames/s and fingertip error of each, the best of `--rounds`, and ours / peer. `--load N` runs N
processes that keep a core busy each beside the measurement (a sweep's trainings).

usage: python benchmarks/retarget_vs_peer.py --peer-python /tmp/peer/bin/python [--rounds 2] [--load 2]
  (the peer's environment: python -m venv /tmp/peer; /tmp/peer/bin/pip install dex-retargeting==0.5.0
   torch six)
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from retarget_speed import HANDS as SHARED_HANDS  # noqa: E402
from retarget_speed import SHARED  # noqa: E402

HANDS = {name: SHARED_HANDS[name] for name in ("shadow", "allegro", "inspire")}
"""The hands both sides retarget to (dex-retargeting has no Barrett or Panda config)."""
PEER_LINE = re.compile(r"(\S+)\.npz (\w+): frames=(\d+) fps=(\d+) tip_err_mm mean=([\d.]+)")


def burn(stop: float) -> None:
    """Keep one core busy until `stop` (time.time())."""
    x = 0
    while time.time() < stop:
        x = (x * 31 + 7) % 1000003


def ours(seq: str, hand: str, threads: int) -> dict[str, float]:
    cmd = [sys.executable, "-m", "unibyd.cli", "retarget", "--demo", str(SHARED / "data/grab_s1" / f"{seq}.npz"),
           "--hand", str(SHARED / "assets/hands" / HANDS[hand]), "--objects", str(SHARED / "assets/objects"),
           "--fps", "30", "--no-cache", "--json", "--retarget-threads", str(threads)]  # fmt: skip
    t0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    wall = time.perf_counter() - t0
    info = json.loads(out)
    return {"fps": info["frames_per_s"], "tip": info["fingertip_err_mm"], "pen": info["max_penetration_mm"],
            "frames": info["frames"], "wall": wall}  # fmt: skip


def peer(python: str, seq: str) -> dict[str, dict[str, float]]:
    cmd = [python, str(SHARED / "tools/peer_dexretarget.py"), str(SHARED / "assets/hands"),
           str(SHARED / "data/grab_s1" / f"{seq}.npz")]  # fmt: skip
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    found = {}
    for m in PEER_LINE.finditer(out):
        found[m.group(2)] = {"frames": int(m.group(3)), "fps": float(m.group(4)), "tip": float(m.group(5))}
    return found


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--peer-python", required=True, help="a Python with dex-retargeting 0.5.0 installed")
    ap.add_argument("--seqs", nargs="+", default=["cubesmall_lift"])
    ap.add_argument("--hands", nargs="+", default=list(HANDS))
    ap.add_argument("--rounds", type=int, default=2, help="rounds, alternating ours and the peer's; best kept")
    ap.add_argument("--load", type=int, default=0, help="processes that keep a core busy each meanwhile")
    args = ap.parse_args()
    if not (SHARED / "data/grab_s1").is_dir():
        sys.exit(f"no GRAB data under {SHARED} (set UNIBYD_SHARED)")
    burners = [mp.Process(target=burn, args=(time.time() + 3600,), daemon=True) for _ in range(args.load)]
    for b in burners:
        b.start()
    best: dict[tuple[str, str, str], dict[str, float]] = {}

    def keep(key: tuple[str, str, str], row: dict[str, float]) -> None:
        if key not in best or row["fps"] > best[key]["fps"]:
            best[key] = row

    try:
        for _ in range(args.rounds):
            for seq in args.seqs:
                for hand, row in peer(args.peer_python, seq).items():
                    if hand in args.hands:
                        keep((seq, hand, "peer"), row)
                for hand in args.hands:
                    keep((seq, hand, "ours"), ours(seq, hand, 1))
                    keep((seq, hand, "ours, torch threads"), ours(seq, hand, 0))
    finally:
        for b in burners:
            b.terminate()
    print(f"{os.cpu_count()} cores, {args.load} busy processes beside it, best of {args.rounds} rounds\n")
    print(f"{'sequence':16s} {'hand':8s} {'run':20s} {'frames':>6s} {'frames/s':>8s} {'tip [mm]':>8s} "
          f"{'pen [mm]':>8s} {'wall [s]':>8s} {'x peer':>7s}")  # fmt: skip
    for seq in args.seqs:
        for hand in args.hands:
            ref = best.get((seq, hand, "peer"))
            for run in ("ours", "ours, torch threads", "peer"):
                r = best.get((seq, hand, run))
                if r is None:
                    continue
                ratio = f"{r['fps'] / ref['fps']:7.2f}" if ref else "      -"
                pen = f"{r['pen']:8.1f}" if "pen" in r else "       -"
                wall = f"{r['wall']:8.1f}" if "wall" in r else "       -"
                print(f"{seq:16s} {hand:8s} {run:20s} {int(r['frames']):6d} {r['fps']:8.0f} {r['tip']:8.1f} "
                      f"{pen} {wall} {ratio}")  # fmt: skip


if __name__ == "__main__":
    main()
