"""A run's metric log: `metrics.jsonl` (one JSON object per epoch, appended) and, when the
`tensorboard` package is installed, TensorBoard event files in `tb/` (x axis: env steps).

A resumed run first drops what a killed run logged after its checkpoint: the JSON lines of later
epochs, and the TensorBoard points from the checkpoint's step on (`purge_step`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from unibyd.fileio import atomic_write

METRICS = "metrics.jsonl"


class RunLog:
    """The metric log of the run folder `run_dir`."""

    def __init__(self, run_dir: Path, tensorboard: bool = True) -> None:
        self.run_dir = run_dir
        self.tensorboard = tensorboard
        self._tb: Any = None  # SummaryWriter; False: unavailable

    def open(self, samples: int) -> None:
        """Start the TensorBoard writer at env step `samples` (0 for a new run)."""
        if self._tb is not None or not self.tensorboard:
            return
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:
            print("note: TensorBoard logs need the tensorboard package (pip install 'unibyd[tensorboard]')")
            self._tb = False
            return
        self._tb = SummaryWriter(str(self.run_dir / "tb"), purge_step=samples or None)

    def write(self, stats: dict[str, Any]) -> None:
        """Append one epoch's metrics (`epoch` and `samples` among them)."""
        self.run_dir.mkdir(parents=True, exist_ok=True)
        with open(self.run_dir / METRICS, "a") as fh:
            fh.write(json.dumps(stats) + "\n")
        self.open(int(stats["samples"]))
        if self._tb:
            for k, v in stats.items():
                if k not in ("epoch", "samples") and isinstance(v, int | float):
                    self._tb.add_scalar(k, v, global_step=int(stats["samples"]))
            self._tb.flush()

    def close(self) -> None:
        if self._tb:
            self._tb.close()
        self._tb = None

    def truncate_after(self, epoch: int) -> None:
        """Drop the JSON lines of epochs after `epoch` (and torn lines)."""
        log = self.run_dir / METRICS
        if not log.exists():
            return
        keep = [x for x in log.read_text().splitlines() if x.strip() and _epoch_of(x) <= epoch]
        atomic_write(log, ("\n".join(keep) + "\n" if keep else "").encode())


def _epoch_of(line: str) -> int:
    try:
        return int(json.loads(line)["epoch"])
    except (ValueError, KeyError, TypeError):
        return 1 << 62  # a torn line: dropped
