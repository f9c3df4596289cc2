"""`unibyd replay` on a synthetic demonstration."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from unibyd.cli import main
from unibyd.human.synth.tasks import synthesize
from unibyd.sim.physics import PhysicsConfig


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory) -> Path:
    return synthesize("lift", seed=1).save(tmp_path_factory.mktemp("demo") / "lift.npz")


def test_replay_prints_the_paper_metrics_and_writes_a_video(demo_file: Path, tmp_path: Path, capsys) -> None:
    args = ["replay", "--demo", str(demo_file), "--hand", "parallel_gripper", "--fps", "30",
            "--cache-dir", str(tmp_path / "cache"), "--json"]  # fmt: skip
    main([*args, "--support", "--video", str(tmp_path / "replay.gif")])
    supported = json.loads(capsys.readouterr().out)
    for key in ("SR", "PE_cm", "OE_deg", "steps", "max_pe_cm", "diverged_at_step", "video"):
        assert key in supported
    assert supported["beta"] == 1.0 and supported["max_pe_cm"] < 3.0 and supported["SR"] == 1.0
    assert (tmp_path / "replay.gif").stat().st_size > 10_000
    main(args)
    baseline = json.loads(capsys.readouterr().out)
    assert baseline["beta"] == 0.0 and baseline["steps"] == supported["steps"]


def test_physics_at_another_rate_keeps_the_timestep() -> None:
    cfg = PhysicsConfig().at_rate(30.0)
    assert cfg.substeps == 8 and cfg.timestep == pytest.approx(PhysicsConfig().timestep)
    with pytest.raises(ValueError, match="unknown solver"):
        PhysicsConfig(solver="magic")  # type: ignore[arg-type]
