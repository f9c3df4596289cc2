"""`unibyd export`: the ONNX graph gives the torch policy's actions with the observation
normalisation baked in; `unibyd deploy` drives the simulator with it."""

from __future__ import annotations

import json

import pytest
import torch

pytest.importorskip("onnxruntime")
pytest.importorskip("onnxscript")

from unibyd.deploy.cli import expert_observations
from unibyd.deploy.export import ExportError, OnnxPolicy
from unibyd.rl.load import RunError, load_run


def test_onnx_gives_the_torch_actions(tiny_run, tmp_path) -> None:
    from unibyd.cli import main

    out = tmp_path / "policy.onnx"
    main(["export", "--run", str(tiny_run), "--out", str(out), "--checkpoint", "last"])
    run = load_run(tiny_run, "last")
    norm = run.model.normaliser
    assert float(norm.count) > 0 and float(norm.mean[norm.mask].abs().max()) > 1e-3  # statistics to bake in
    policy = OnnxPolicy(out)
    assert (policy.obs_size, policy.action_size, policy.control_hz) == (612, 56, 30.0)
    assert json.loads(policy.meta["unibyd.tasks"]) == [t.name for t in run.tasks]
    obs = torch.cat([expert_observations(run, 16), torch.randn(16, 612) * 3])
    with torch.no_grad():
        want = run.model.act(obs, deterministic=True)[0]
        raw = run.model.actor(obs)  # the actor without its normaliser
    got = torch.as_tensor(policy(obs))
    assert (got - want).abs().max() < 1e-5
    assert (got - raw).abs().max() > 1e-3  # the normalisation is in the graph


def test_deploy_runs_the_exported_policy(tiny_run, tmp_path) -> None:
    from unibyd.cli import main

    out = tmp_path / "policy.onnx"
    main(["export", "--run", str(tiny_run), "--out", str(out), "--checkpoint", "last"])
    main(["deploy", "--run", str(tiny_run), "--onnx", str(out), "--checkpoint", "last", "--trials", "2", "--json"])
    summary = json.loads((tiny_run / "deploy.json").read_text())
    row = summary["tasks"][0]
    assert summary["policy"] == str(out) and row["trials"] == 2 and sum(row["outcomes"].values()) == 2
    assert len(row["trial_outcomes"]) == 2


def test_bad_files_are_named(tmp_path) -> None:
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    with pytest.raises(ExportError, match="not a loadable ONNX"):
        OnnxPolicy(bad)
    with pytest.raises(ExportError, match="no such ONNX file"):
        OnnxPolicy(tmp_path / "missing.onnx")
    with pytest.raises(RunError, match="not a run folder"):
        load_run(tmp_path)
