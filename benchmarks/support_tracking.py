"""How closely the object support makes the object follow the demo (full support, beta = 1).

Replays a retargeted GRAB demo (default cubesmall_lift, Shadow hand) with the object support at the
paper's gains and at the defaults, evaluated once per control step (held over the substeps, as a
policy-rate controller would) or at every physics substep (what the backends do). Prints the object
position error percentiles [cm], the largest orientation error [deg], the paper's SR for the one
episode, and diverged resets.

usage: python benchmarks/support_tracking.py [--seq cubesmall_lift] [--hand shadow] [--substeps 4]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import warnings
from pathlib import Path

import numpy as np

warnings.filterwarnings("ignore")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from retarget_speed import HANDS, SHARED  # noqa: E402


def control_rate_replay(scene, expert, shape, cfg):
    """`replay`, but the support wrench computed once per control step from the read tensors."""
    import torch

    from unibyd.bench.metrics import orientation_error, position_error
    from unibyd.sim.backend import make_backend
    from unibyd.sim.replay import expert_ctrl
    from unibyd.sim.state import expert_state
    from unibyd.sim.support import ObjectInertia, support_wrench

    backend = make_backend(scene, 1, nthread=1)
    backend.reset(np.zeros(1, dtype=np.int64), expert_state(scene, expert, 0)[None])
    ctrl, inertia, ten = expert_ctrl(scene, expert, shape), ObjectInertia.of(scene), backend.tensors
    goal = [torch.as_tensor(getattr(expert, k)) for k in ("obj_pos", "obj_quat", "obj_linvel", "obj_angvel")]
    pos, quat, diverged = [], [], 0
    for k in range(expert.num_steps - 1):
        backend.set_ctrl(ctrl[k + 1][None])
        o = [x.double() for x in (ten.obj_pos, ten.obj_quat, ten.obj_linvel, ten.obj_angvel)]
        g = [x[k + 1 : k + 2] for x in goal]
        backend.set_object_wrench(support_wrench(1.0, o[0], o[1], o[2], o[3], g[0], g[1], g[2], g[3], inertia, cfg))
        diverged += int(backend.step().sum())
        pos.append(ten.obj_pos[0].numpy().copy())
        quat.append(ten.obj_quat[0].numpy().copy())
    return (
        position_error(np.array(pos), expert.obj_pos[1:]),
        orientation_error(np.array(quat), expert.obj_quat[1:]),
        diverged,
    )


def main() -> None:
    from unibyd.bench.metrics import episode_success
    from unibyd.hands.load import load_hand
    from unibyd.human.demo import load_demo
    from unibyd.human.prepare import prepare_demo
    from unibyd.retarget.pipeline import RetargetConfig, default_cache_dir, retarget_demo
    from unibyd.sim.physics import PhysicsConfig
    from unibyd.sim.replay import replay
    from unibyd.sim.scene import build_scene
    from unibyd.sim.support import SupportConfig
    from unibyd.sim.table import table_of

    ap = argparse.ArgumentParser()
    ap.add_argument("--seq", default="cubesmall_lift")
    ap.add_argument("--hand", default="shadow")
    ap.add_argument("--substeps", type=int, default=4)
    args = ap.parse_args()
    objects = [SHARED / "assets" / "objects"]
    demo = load_demo(SHARED / "data" / "grab_s1" / f"{args.seq}.npz")
    hand = load_hand(str(SHARED / "assets" / "hands" / HANDS[args.hand]))
    expert, _ = retarget_demo(demo, {"right": hand}, RetargetConfig(), objects, cache_dir=default_cache_dir())
    prepared = prepare_demo(demo, fps=60.0, side="right", object_dirs=objects)
    shape = prepared.shape(objects)
    scene = build_scene(
        {"right": hand},
        shape,
        table_of(prepared, shape),
        expert.obj_pos[0],
        physics=PhysicsConfig(substeps=args.substeps),
    )
    paper, default = SupportConfig.paper(), SupportConfig()
    runs = [
        ("paper gains, per control step", paper, "control"),
        ("paper gains x20, per control step", dataclasses.replace(paper, kp_cfg=200.0), "control"),
        ("paper gains x40, per control step", dataclasses.replace(paper, kp_cfg=400.0), "control"),
        ("paper gains, per substep", paper, "substep"),
        ("defaults (1000, 10), per substep", default, "substep"),
        ("defaults, implicit PD, per substep", dataclasses.replace(default, implicit=True), "substep"),
        ("defaults, no gravity compensation", dataclasses.replace(default, gravity_compensation=False), "substep"),
    ]
    print(f"{args.seq} / {args.hand}, {expert.num_steps} steps, {args.substeps} substeps, object "
          f"{scene.model.body_mass[scene.object_body] * 1e3:.0f} g")  # fmt: skip
    print(
        f"{'support':40s} {'PE p50':>7s} {'p90':>6s} {'max':>6s} {'mean':>6s} [cm] {'OE max':>7s} {'>30deg':>6s}"
        "  SR  diverged"
    )
    for name, cfg, where in runs:
        if where == "control":
            pe, oe, div = control_rate_replay(scene, expert, shape, cfg)
        else:
            r = replay(scene, expert, 1.0, cfg, shape=shape)
            pe, oe, div = r.pe, r.oe, int(r.diverged_at is not None)
        p = np.percentile(pe * 100, [50, 90, 100])
        print(f"{name:40s} {p[0]:7.2f} {p[1]:6.2f} {p[2]:6.2f} {pe.mean() * 100:6.2f}      {np.rad2deg(oe.max()):7.1f} "
              f"{int((oe > np.deg2rad(30)).sum()):6d}  {int(episode_success(pe, oe))}   {div}")  # fmt: skip


if __name__ == "__main__":
    main()
