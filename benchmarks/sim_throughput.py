"""Control steps per second of the batched CPU backend, beside raw MuJoCo on the same model.

The scene is a task scene (hand, object, table) whose envs start at frames spread over a retargeted
demo (GRAB `cubesmall_lift` from ../shared when present, else the synthetic `lift`), holding the
expert's targets of that frame, so the envs have the contacts of real grasps. Per thread count:
  - raw rollout: `mujoco.rollout` called once per control step (`substeps` physics steps, the same
    model, threads and preallocated outputs, nothing read) - what the backend is built on;
  - raw mj_step loop: one `MjData` per env, `mj_step` in a Python loop (1 thread);
  - backend: `CpuBackend.step()` with every task tensor gathered;
  - backend + support: the object support on (substeps one rollout call each).
Ratios are taken within one run. Prints env steps/s (control steps x envs per second).

`--sim warp` instead times the MuJoCo Warp backend (`WarpBackend.step()` with the task tensors
gathered, with and without support) for each `--envs` count, beside the CPU backend on all cores at
the same count, on Warp's preferred device (a GPU when there is one; Warp's CPU device otherwise,
slowly). Its first step compiles the kernels and is not timed. The last columns are the contact and
constraint-row buffers per world the Warp backend ended with (they grow where a grasp overflows them).

usage: python benchmarks/sim_throughput.py [--hand shadow] [--envs 256] [--steps 50] [--threads 1 2]
       python benchmarks/sim_throughput.py --sim warp --hand shadow --envs 1024 4096 8192 [--device cuda:0]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

warnings.filterwarnings("ignore")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from retarget_speed import HANDS, SHARED  # noqa: E402


def _task(hand_name: str):
    from unibyd.hands.load import load_hand
    from unibyd.human.demo import load_demo
    from unibyd.human.prepare import prepare_demo
    from unibyd.human.synth.tasks import synthesize
    from unibyd.retarget.pipeline import RetargetConfig, default_cache_dir, retarget_demo
    from unibyd.sim.physics import PhysicsConfig
    from unibyd.sim.scene import build_scene
    from unibyd.sim.table import table_of

    source = str(SHARED / "assets" / "hands" / HANDS[hand_name]) if hand_name in HANDS else hand_name
    hand = load_hand(source)
    grab = SHARED / "data" / "grab_s1" / "cubesmall_lift.npz"
    objects = [SHARED / "assets" / "objects"]
    demo = load_demo(grab) if grab.exists() else synthesize("lift", seed=0)
    expert, _ = retarget_demo(demo, {"right": hand}, RetargetConfig(), objects, cache_dir=default_cache_dir())
    prepared = prepare_demo(demo, fps=60.0, side="right", object_dirs=objects)
    shape = prepared.shape(objects)
    scene = build_scene({"right": hand}, shape, table_of(prepared, shape), expert.obj_pos[0], physics=PhysicsConfig())
    return scene, expert, shape, demo.source


class _RawRollout:
    """`mujoco.rollout` once per control step on preallocated arrays, nothing read."""

    def __init__(self, model, states: np.ndarray, ctrl: np.ndarray, substeps: int, nthread: int) -> None:
        import mujoco
        from mujoco import rollout

        n = len(states)
        self.pool = rollout.Rollout(nthread=nthread if nthread > 1 else 0)
        self.datas = [mujoco.MjData(model) for _ in range(nthread)]
        self.models, self.state, self.substeps, self.chunk = (
            [model] * n,
            states.copy(),
            substeps,
            max(1, n // (4 * nthread)),
        )
        self.control = np.repeat(ctrl[:, None, :], substeps, axis=1).copy()
        self.out_s = np.zeros((n, substeps, states.shape[1]))
        self.out_d = np.zeros((n, substeps, model.nsensordata))

    def step(self) -> None:
        self.pool.rollout(
            self.models, self.datas, self.state, self.control, skip_checks=True, nstep=self.substeps,
            state=self.out_s, sensordata=self.out_d, chunk_size=self.chunk,
        )  # fmt: skip
        self.state[:] = self.out_s[:, -1]


class _MjStepLoop:
    """One `MjData` per env, `mj_step` in a Python loop."""

    def __init__(self, model, states: np.ndarray, ctrl: np.ndarray, substeps: int) -> None:
        import mujoco

        self.model, self.substeps, self.datas = model, substeps, [mujoco.MjData(model) for _ in states]
        for d, s, c in zip(self.datas, states, ctrl, strict=True):
            mujoco.mj_setState(model, d, s, mujoco.mjtState.mjSTATE_FULLPHYSICS)
            d.ctrl[:] = c

    def step(self) -> None:
        import mujoco

        for d in self.datas:
            for _ in range(self.substeps):
                mujoco.mj_step(self.model, d)


def _rate(fn, steps: int, envs: int) -> float:
    fn()  # warm-up
    t = time.perf_counter()
    for _ in range(steps):
        fn()
    return steps * envs / (time.perf_counter() - t)


def main() -> None:
    import mujoco
    import torch

    from unibyd.sim.backend import make_backend

    ap = argparse.ArgumentParser()
    ap.add_argument("--hand", default="shadow", help=f"one of {list(HANDS)} or any load_hand source")
    ap.add_argument("--envs", type=int, nargs="+", default=[256])
    ap.add_argument("--sim", default="cpu", choices=["cpu", "warp"])
    ap.add_argument("--device", default=None, help="Warp device (default: Warp's preferred one)")
    ap.add_argument("--steps", type=int, default=50, help="control steps timed per measurement")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args()
    torch.set_num_threads(1)
    scene, expert, shape, source = _task(args.hand)
    if args.sim == "warp":
        _warp(scene, expert, shape, source, args)
        return
    model, n = scene.model, args.envs[0]
    states, ctrl, target = _starts(scene, expert, shape, n)
    substeps = scene.physics.substeps if scene.physics else 1
    print(f"{args.hand} on {source}: nq {model.nq}, nv {model.nv}, nu {model.nu}, ngeom {model.ngeom}, "
          f"{substeps} substeps of {model.opt.timestep * 1e3:.2f} ms, {n} envs")  # fmt: skip
    data = mujoco.MjData(model)
    ncon = []
    for s in states:
        mujoco.mj_setState(model, data, s, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        mujoco.mj_forward(model, data)
        ncon.append(data.ncon)
    print(f"contacts per env at the start: mean {np.mean(ncon):.1f}, max {max(ncon)}")
    print(f"{'threads':>7s} {'raw rollout':>12s} {'raw mj_step':>12s} {'backend':>10s} {'ratio':>6s} {'+support':>10s}")
    for nthread in args.threads:
        raw = _RawRollout(model, states, ctrl, substeps, nthread)
        r_raw = _rate(raw.step, args.steps, n)
        r_loop = (
            _rate(_MjStepLoop(model, states, ctrl, substeps).step, max(5, args.steps // 5), n)
            if nthread == 1
            else float("nan")
        )
        r_backend, r_support = _backend_rates(make_backend(scene, n, nthread=nthread), states, ctrl, target, args.steps)
        print(f"{nthread:7d} {r_raw:12.0f} {r_loop:12.0f} {r_backend:10.0f} {r_backend / r_raw:6.2f} {r_support:10.0f}")
        raw.pool.close()


def _backend_rates(backend, states: np.ndarray, ctrl: np.ndarray, target, steps: int) -> tuple[float, float]:
    """Env steps/s of `backend.step()` holding the expert's targets, without and with full support."""
    n = len(states)
    backend.reset(np.arange(n), states)
    backend.set_ctrl(ctrl)
    plain = _rate(backend.step, steps, n)
    backend.reset(np.arange(n), states)
    backend.set_object_support(target, 1.0)
    return plain, _rate(backend.step, steps, n)


def _starts(scene, expert, shape, n: int):
    """States (n, nstate), expert targets (n, nu) and support targets at n frames spread over the demo."""
    import torch

    from unibyd.sim.replay import expert_ctrl
    from unibyd.sim.state import expert_state
    from unibyd.sim.support import ObjectTarget

    frames = np.linspace(0, expert.num_steps - 1, n).round().astype(int)
    states = np.stack([expert_state(scene, expert, int(f)) for f in frames])
    ctrl = expert_ctrl(scene, expert, shape, frames=frames)
    keys = ("obj_pos", "obj_quat", "obj_linvel", "obj_angvel")
    return states, ctrl, ObjectTarget(*(torch.as_tensor(getattr(expert, k)[frames]) for k in keys))


def _warp(scene, expert, shape, source: str, args) -> None:
    from unibyd.sim.cpu import CpuBackend
    from unibyd.sim.warp import WarpBackend

    model = scene.model
    print(f"{args.hand} on {source}: nq {model.nq}, nv {model.nv}, ngeom {model.ngeom}; MuJoCo Warp vs CPU backend")
    print(f"{'envs':>6s} {'device':>8s} {'warp':>10s} {'+support':>10s} {'cpu (all cores)':>16s} {'warp/cpu':>9s}"
          f" {'nconmax':>8s} {'njmax':>6s}")  # fmt: skip
    for n in args.envs:
        states, ctrl, target = _starts(scene, expert, shape, n)
        warp = WarpBackend(scene, n, device=args.device)
        r_warp, r_support = _backend_rates(warp, states, ctrl, target, args.steps)
        cpu = CpuBackend(scene, n)
        cpu.reset(np.arange(n), states)
        cpu.set_ctrl(ctrl)
        r_cpu = _rate(cpu.step, max(2, args.steps // 5), n)
        cpu.close()
        print(f"{n:6d} {warp.device!s:>8s} {r_warp:10.0f} {r_support:10.0f} {r_cpu:16.0f} {r_warp / r_cpu:9.2f}"
              f" {warp.nconmax:8d} {warp.njmax:6d}")  # fmt: skip


if __name__ == "__main__":
    os.environ.setdefault("MUJOCO_GL", "egl")
    main()
