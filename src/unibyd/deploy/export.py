"""`unibyd export`: a trained policy as one self-contained ONNX file.

The graph is the deterministic policy `mu(o)`: observations `obs` (N, O) float32 in, the action mean
`action` (N, A) float32 out, with the running observation normalisation (mean, variance, clip) baked
in as constants, so a robot runtime feeds raw observations. The mean is not clipped: the runtime
clips it (`deploy.loop`) and counts what fell outside the bounds. Metadata (`metadata_props`) say what
the graph expects: sizes, the control rate, the soft action bound, the tasks and hands, the epoch, and
the observation layout (part name -> [start, stop]).

Needs the `onnx` extra (`pip install 'unibyd[onnx]'`: onnx, onnxscript, onnxruntime).
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import tempfile
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch import Tensor, nn

from unibyd.errors import UniBYDError
from unibyd.fileio import atomic_write

if TYPE_CHECKING:
    from unibyd.rl.load import LoadedRun
    from unibyd.rl.networks import ActorCritic


class ExportError(UniBYDError, RuntimeError):
    """The policy could not be exported, or the exported graph disagrees with torch."""


def _require(module: str) -> Any:
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise ExportError(f"{module} is not installed: pip install 'unibyd[onnx]'") from None


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """The exporter's progress lines, warnings and log records (torchvision absent, ...) silenced."""
    log = logging.getLogger("torch.onnx")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            yield
    finally:
        log.setLevel(level)


class PolicyMean(nn.Module):
    """`obs (N, O) -> mu (N, A)`: the policy's mean (the actor behind its observation normaliser; a
    residual policy's base included)."""

    def __init__(self, model: ActorCritic) -> None:
        super().__init__()
        self.model = model

    def forward(self, obs: Tensor) -> Tensor:
        return self.model.mean(obs)


def metadata(run: LoadedRun) -> dict[str, str]:
    """What a runtime needs to know about the graph, as strings (ONNX `metadata_props`)."""
    from unibyd.mdp.observations import ObsLayout

    task = run.tasks[0]
    layout = ObsLayout.of(run.cfg.env.obs)
    return {
        "unibyd.obs_size": str(layout.size),
        "unibyd.action_size": str(int(run.model.log_std.shape[0])),
        "unibyd.control_hz": f"{1.0 / task.targets.dt:.6g}",
        "unibyd.mu_bound": str(run.cfg.ppo.mu_bound),
        "unibyd.tasks": json.dumps([t.name for t in run.tasks]),
        "unibyd.hands": json.dumps(sorted({h.name for t in run.tasks for h in t.scene.hands.values()})),
        "unibyd.epoch": str(run.epoch),
        "unibyd.checkpoint": str(run.path),
        "unibyd.obs_layout": json.dumps({k: [v.start, v.stop] for k, v in layout.parts.items()}),
    }


def export_onnx(run: LoadedRun, out: Path, check_obs: Tensor) -> dict[str, Any]:
    """Write `run`'s policy to `out` (atomically) and check it: ONNX Runtime and torch on `check_obs`
    (N, O) must agree within 1e-4. Returns a summary (path, sizes, max abs difference)."""
    onnx = _require("onnx")
    _require("onnxscript")
    module = PolicyMean(run.model).eval()
    example = check_obs[:2].float()
    with tempfile.TemporaryDirectory() as tmp, torch.no_grad(), _quiet():
        path = Path(tmp) / "policy.onnx"
        try:
            torch.onnx.export(
                module, (example,), str(path), input_names=["obs"], output_names=["action"],
                dynamic_shapes=({0: torch.export.Dim("batch")},), dynamo=True, external_data=False, verbose=False,
            )  # fmt: skip
        except Exception as e:  # the exporter raises many types
            raise ExportError(f"torch.onnx.export failed: {e}") from e
        proto = onnx.load(str(path))
    del proto.metadata_props[:]
    for k, v in metadata(run).items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = k, v
    buf = io.BytesIO()
    onnx.save(proto, buf)
    atomic_write(out, buf.getvalue())
    policy = OnnxPolicy(out)
    with torch.no_grad():
        want = module(check_obs.float()).numpy()
    diff = float(np.abs(policy(check_obs.numpy()) - want).max())
    if not diff <= 1e-4:
        out.unlink(missing_ok=True)
        raise ExportError(f"ONNX Runtime and torch disagree by {diff:.3g} on {len(check_obs)} observations")
    return {"onnx": str(out), "obs_size": policy.obs_size, "action_size": policy.action_size,
            "control_hz": policy.control_hz, "epoch": run.epoch, "checked_obs": len(check_obs),
            "max_abs_diff": diff}  # fmt: skip


class OnnxPolicy:
    """An exported policy under ONNX Runtime (CPU): `policy(obs (N, O)) -> action mean (N, A)`."""

    def __init__(self, path: Path | str) -> None:
        ort = _require("onnxruntime")
        path = Path(path)
        if not path.exists():
            raise ExportError(f"{path}: no such ONNX file")
        try:
            self.session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        except Exception as e:  # onnxruntime raises its own types
            raise ExportError(f"{path}: not a loadable ONNX policy ({e})") from None
        self.meta: dict[str, str] = dict(self.session.get_modelmeta().custom_metadata_map)
        if "unibyd.obs_size" not in self.meta:
            raise ExportError(f"{path}: no UniBYD metadata (not written by `unibyd export`)")
        self.obs_size = int(self.meta["unibyd.obs_size"])
        self.action_size = int(self.meta["unibyd.action_size"])
        self.control_hz = float(self.meta["unibyd.control_hz"])
        self.mu_bound = float(self.meta["unibyd.mu_bound"])

    def __call__(self, obs: np.ndarray | Tensor) -> np.ndarray:
        x = obs.detach().cpu().numpy() if isinstance(obs, Tensor) else np.asarray(obs)
        x = np.ascontiguousarray(x, dtype=np.float32).reshape(-1, self.obs_size)
        return self.session.run(["action"], {"obs": x})[0]
