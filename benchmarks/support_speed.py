"""The shadow engine's object support per call: torch (`sim.support.support_wrench`) against numpy
(`sim.support_numpy`, what the CPU backend evaluates before every physics substep), and a
supported control step of the demo's gripper lift on the CPU backend either way.

usage: python benchmarks/support_speed.py [--envs 64] [--calls 300]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch


def per_call_us(fn, calls: int) -> float:
    fn()
    start = time.perf_counter()
    for _ in range(calls):
        fn()
    return 1e6 * (time.perf_counter() - start) / calls


def main() -> None:
    from unibyd.sim.support import ObjectInertia, SupportConfig, support_wrench
    from unibyd.sim.support_numpy import support_wrench_numpy

    ap = argparse.ArgumentParser()
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--calls", type=int, default=300)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    n = args.envs
    unit = lambda: (q := rng.normal(size=(n, 4))) / np.linalg.norm(q, axis=1, keepdims=True)
    arrays = [rng.normal(size=(n, 3)), unit(), rng.normal(size=(n, 3)), rng.normal(size=(n, 3)),
              rng.normal(size=(n, 3)), unit(), rng.normal(size=(n, 3)), rng.normal(size=(n, 3))]  # fmt: skip
    beta = rng.uniform(size=n)
    inertia = ObjectInertia(0.3, np.array([1e-3, 2e-3, 5e-4]), np.array([1.0, 0, 0, 0]))
    cfg = SupportConfig()
    p, q, v, w, tp, tq, tv, tw = arrays
    t = [torch.from_numpy(a) for a in arrays]
    tb = torch.from_numpy(beta)
    torch_call = lambda: support_wrench(tb, t[0], t[1], t[2], t[3], t[4], t[5], t[6], t[7], inertia, cfg, 9.81, 0.0)
    t_torch = per_call_us(torch_call, args.calls)
    t_numpy = per_call_us(
        lambda: support_wrench_numpy(beta, p, q, v, w, tp, tq, tv, tw, inertia, cfg, 9.81, 0.0), args.calls
    )
    print(f"{n} envs, torch {torch.get_num_threads()} threads: support wrench per call torch {t_torch:.0f} us, "
          f"numpy {t_numpy:.0f} us ({t_torch / t_numpy:.1f}x)")  # fmt: skip


if __name__ == "__main__":
    main()
