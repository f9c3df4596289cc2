"""The best checkpoint: the top periodic evaluations kept as candidates, re-evaluated at the end.

A periodic evaluation has `TrainConfig.eval_trials` (16) trials, and after a breakthrough its SR can
swing between checks (the Inspire's: 1.0, 0.94, 0, 0, 0.81 over five checks), so the first highest
periodic SR is a noisy pick: on that run it chose a checkpoint that scored 78 % over 100 trials where
the last one scored 81 %. The trainer keeps its `TrainConfig.keep_top` best periodic checkpoints by
`score` in `RUN/candidates/epoch<e>.pt`; at the end of training `select_best` evaluates each of
them and the last checkpoint on `TrainConfig.select_trials` trials, all with the same seeded
perturbations, writes the highest as `best.pt` and the
scores as `RUN/selection.json`. The selection's trials are the `validation` stream, the periodic
checks' the `periodic` one: neither shares a perturbation with the test trials (`rl.evaluate`).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING

from unibyd.fileio import atomic_write

if TYPE_CHECKING:
    from unibyd.rl.runner import Trainer

CANDIDATES = "candidates"
SELECTION = "selection.json"
SELECT_SEED = 7_654_321
"""Seed of the selection's perturbations (periodic checks use the epoch, `unibyd eval` its `--seed`)."""

Score = tuple[float, float, float]


def score(result: dict[str, float], prefix: str = "") -> Score:
    """The ranking of an evaluation: SR, then the share of the window lasted, then the lower PE."""
    return result[f"{prefix}SR"], result[f"{prefix}lasted"], -result[f"{prefix}PE_cm"]


@dataclasses.dataclass
class Candidates:
    """The `keep` highest-scoring periodic checkpoints: (score, epoch), best first. On equal scores
    the earlier stays."""

    keep: int
    entries: list[tuple[Score, int]] = dataclasses.field(default_factory=list)

    def offer(self, s: Score, epoch: int) -> tuple[bool, list[int]]:
        """Rank `epoch`'s score; returns whether it is kept and the epochs it pushed out."""
        if self.keep <= 0:
            return False, []
        ranked = sorted([*self.entries, (s, epoch)], key=lambda e: (e[0], -e[1]), reverse=True)
        self.entries, dropped = ranked[: self.keep], ranked[self.keep :]
        return (s, epoch) in self.entries, [e for _, e in dropped]

    def to_list(self) -> list[list]:
        return [[list(s), e] for s, e in self.entries]

    @classmethod
    def from_list(cls, keep: int, rows: list[list]) -> Candidates:
        return cls(keep, [((float(s[0]), float(s[1]), float(s[2])), int(e)) for s, e in rows])


def candidate_path(run_dir: Path, epoch: int) -> Path:
    return run_dir / CANDIDATES / f"epoch{epoch}.pt"


def _finished(run_dir: Path, epochs: list[int], trials: int) -> dict | None:
    """The selection already written for these candidate epochs and trials (with its `best.pt`), if any."""
    from unibyd.rl.runner import BEST

    path = run_dir / SELECTION
    if not path.exists() or not (run_dir / BEST).exists():
        return None
    selection = json.loads(path.read_text())
    same = [r["epoch"] for r in selection["candidates"]] == epochs and selection["trials"] == trials
    return selection if same and selection["seed"] == SELECT_SEED and selection.get("stream") == "validation" else None


def select_best(trainer: Trainer) -> dict | None:
    """Re-evaluate the candidates and the last checkpoint (`trainer.run_dir/checkpoint.pt`) on
    `select_trials` trials each; the highest `score` becomes `best.pt`. Returns the selection (also
    written to `selection.json`), or None when there is nothing to choose between (fewer than two
    checkpoints, or no run folder). A selection already written for the same candidates and trials
    (a finished run resumed) is returned as it is. The trainer's model is left as it was."""
    import time

    import torch

    from unibyd.rl.evaluate import EvalConfig
    from unibyd.rl.networks import load_model
    from unibyd.rl.runner import BEST, CHECKPOINT

    run_dir = trainer.run_dir
    if run_dir is None or not trainer.is_writer:
        return None
    files = {e: candidate_path(run_dir, e) for _, e in trainer.candidates.entries}
    files = {e: p for e, p in files.items() if p.exists()}
    if (run_dir / CHECKPOINT).exists() and trainer.epoch not in files:
        files[trainer.epoch] = run_dir / CHECKPOINT
    if len(files) < 2:
        return None
    done = _finished(run_dir, sorted(files), trainer.cfg.select_trials)
    if done is not None:  # a finished run resumed (a bench entry killed in its final evaluation)
        return done
    periodic = {e: list(s) for s, e in trainer.candidates.entries}
    current = {k: v.clone() for k, v in trainer.model.state_dict().items()}
    cfg = EvalConfig(trials=trainer.cfg.select_trials, seed=SELECT_SEED, stream="validation")
    rows, t0 = [], time.perf_counter()
    try:
        for epoch, path in sorted(files.items()):
            load_model(trainer.model, torch.load(path, weights_only=False)["model"], path)
            result = trainer.evaluate_policy(cfg)
            rows.append({"epoch": epoch, "file": path.name, "periodic": periodic.get(epoch), **result})
    finally:
        trainer.model.load_state_dict(current)
    winner = max(rows, key=lambda r: (score(r), r["epoch"]))
    atomic_write(run_dir / BEST, files[winner["epoch"]].read_bytes())
    selection = {"trials": cfg.trials, "seed": cfg.seed, "stream": cfg.stream, "chosen": winner["epoch"],
                 "candidates": rows, "seconds": time.perf_counter() - t0}  # fmt: skip
    atomic_write(run_dir / SELECTION, json.dumps(selection, indent=1).encode())
    return selection
