"""LM's sweep over the smoothness coupling (`IKConfig.sweep`): with a strong smoothness weight the
Jacobi sweep (every frame towards its neighbours' old solutions at once) does not settle, the
red-black (Gauss-Seidel) sweep does."""

from __future__ import annotations

import dataclasses

from unibyd.hands.load import load_hand
from unibyd.human.synth.tasks import synthesize
from unibyd.retarget.ik import IKConfig
from unibyd.retarget.pipeline import RetargetConfig, retarget_demo


def _tip_error_mm(ik: IKConfig) -> float:
    demo = synthesize("pour", seed=0)
    cfg = RetargetConfig(fps=30.0, ik=ik)
    _, report = retarget_demo(demo, {"right": load_hand("three_finger")}, cfg, cache_dir=None)
    return report.hands[0].fingertip_err_mm


def test_red_black_settles_where_jacobi_does_not() -> None:
    """The built-in three-finger hand's synthetic pour at smoothness weight 10 with each hinge's own
    lever (measured: Jacobi 31.1 mm mean fingertip error, 28.1 mm with 50 iterations; red-black with
    50 iterations 14.7 mm, below the default's 17.0 at weight 2)."""
    strong = IKConfig(hinge_lever=None, smooth_weight=10.0, max_iters=50)
    jacobi = _tip_error_mm(strong)
    red_black = _tip_error_mm(dataclasses.replace(strong, sweep="red_black"))
    assert red_black < 0.6 * jacobi and red_black < 17.0
