"""Physics steps/s of each hand as UniBYD builds it, next to the source model compiled by MuJoCo alone.

For every built-in hand (and the URDF hands in ../shared when present) this times a bare `mj_step`
loop, 1 thread, on (a) `HandModel.model` holding its home pose under its position actuators and
(b) the raw source model as MuJoCo compiles it (no floating wrist, sites, actuators or exclusions;
URDF visuals MuJoCo cannot read dropped), both from the same home pose. With nothing to hold them
the raw fingers fall into self-contact under gravity, which costs time, so the raw model is also
timed with gravity off (it then stays at home like ours): `ours / raw(g=0)` is what our model
building costs per step (6 wrist DoF, actuators), `ours / raw` what a user sees against the file.
Run: `make bench` or `python benchmarks/hands_step.py [--steps N]`.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco

from unibyd.hands import builtin
from unibyd.hands.load import load_hand
from unibyd.hands.morphology import home_qpos
from unibyd.hands.urdf import urdf_to_xml


def steps_per_second(model: mujoco.MjModel, data: mujoco.MjData, steps: int) -> float:
    """Best of 3 timed runs of `steps` bare mj_step calls."""
    best = 0.0
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        best = max(best, steps / (time.perf_counter() - start))
    return best


def raw_model(source: str) -> mujoco.MjModel:
    """The source hand compiled by MuJoCo without any UniBYD additions."""
    if source.endswith(".urdf"):
        return mujoco.MjSpec.from_string(urdf_to_xml(Path(source))[0]).compile()
    return builtin.build_spec(builtin.split_name(source)[0]).compile()


def main() -> None:
    parser = argparse.ArgumentParser(description="Physics steps/s of each hand, UniBYD model vs raw source.")
    parser.add_argument("--steps", type=int, default=4000)
    args = parser.parse_args()
    sources = [n for n in builtin.BUILDERS]
    shared = Path(os.environ.get("UNIBYD_SHARED", Path(__file__).resolve().parents[2] / "shared")) / "assets/hands"
    if shared.is_dir():
        sources += [str(p) for p in sorted(shared.glob("*/*_right.urdf"))]
        sources += [str(shared / "panda_gripper/panda_gripper_glb.urdf"), str(shared / "barrett_hand/bhand_model.urdf")]
    print(f"mujoco {mujoco.__version__}, {args.steps} steps, best of 3, 1 thread")
    print(f"{'hand':34s} {'nv':>3s} {'UniBYD':>10s} {'raw':>10s} {'raw g=0':>10s} {'/raw':>5s} {'/raw g=0':>8s}")
    for source in sources:
        hand = load_hand(source)
        ours = steps_per_second(hand.model, hand.make_data(), args.steps)
        raw = raw_model(source)
        data = mujoco.MjData(raw)
        data.qpos[:] = home_qpos(raw)
        base = steps_per_second(raw, data, args.steps)
        raw.opt.gravity[:] = 0.0
        data = mujoco.MjData(raw)
        data.qpos[:] = home_qpos(raw)
        still = steps_per_second(raw, data, args.steps)
        print(
            f"{hand.name:34s} {hand.model.nv:3d} {ours:8.0f}/s {base:8.0f}/s {still:8.0f}/s"
            f" {ours / base:5.2f} {ours / still:8.2f}"
        )


if __name__ == "__main__":
    main()
