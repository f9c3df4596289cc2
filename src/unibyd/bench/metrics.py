"""The paper's evaluation metrics (section "Evaluation Metrics" and appendix "Success and Failure Criteria").

- Per step: position error `PE_t = |p_t - p^E_t|` [m] and orientation error `OE_t`, the smallest
  rotation angle between the object's and the target's orientation [rad].
- An episode succeeds iff every step has `PE_t <= 3 cm` and `OE_t <= 30 deg` (`<=` everywhere; the
  appendix writes `< 30 deg` once, the metric definition `<=`).
- SR: the fraction of successful episodes. PE, OE: the mean over all steps of the successful episodes,
  reported in cm and degrees; when no episode succeeds, 3 cm and 30 deg (the paper's defaults).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

POS_TOL_M = 0.03
ROT_TOL_RAD = float(np.deg2rad(30.0))
SR_GOAL = 0.8
"""Periodic evaluation SR whose first crossing is reported (env steps, minutes and epoch to SR)."""


def first_at_goal(records: Sequence[dict[str, Any]], goal: float = SR_GOAL) -> dict[str, Any] | None:
    """The first of a run's logged epochs (`metrics.jsonl` records, or an entry's `curve`) whose
    periodic evaluation SR (`eval/SR`) reached `goal`; None if none did."""
    return next((m for m in records if m.get("eval/SR", -1.0) >= goal), None)


def position_error(pos: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(T,) [m] from positions (T, 3)."""
    return np.linalg.norm(np.asarray(pos) - np.asarray(target), axis=-1)


def orientation_error(quat: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(T,) [rad] from unit quaternions (T, 4), sign-invariant."""
    dot = np.abs(np.sum(np.asarray(quat) * np.asarray(target), axis=-1))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


def episode_success(pe: np.ndarray, oe: np.ndarray, pos_tol: float = POS_TOL_M, rot_tol: float = ROT_TOL_RAD) -> bool:
    """True iff every step is within both tolerances."""
    return bool(np.all(np.asarray(pe) <= pos_tol) and np.all(np.asarray(oe) <= rot_tol))


@dataclasses.dataclass(frozen=True)
class Metrics:
    """SR in [0, 1], PE [cm], OE [deg] over `episodes` episodes."""

    sr: float
    pe_cm: float
    oe_deg: float
    episodes: int

    def as_dict(self) -> dict[str, float | int]:
        return {"SR": self.sr, "PE_cm": self.pe_cm, "OE_deg": self.oe_deg, "episodes": self.episodes}


def summarise(errors: Sequence[tuple[np.ndarray, np.ndarray]]) -> Metrics:
    """SR / PE / OE of episodes given as (PE (T,) [m], OE (T,) [rad]) pairs."""
    if not errors:
        raise ValueError("no episodes to summarise")
    ok = [(pe, oe) for pe, oe in errors if episode_success(pe, oe)]
    if not ok:
        return Metrics(0.0, POS_TOL_M * 100, float(np.rad2deg(ROT_TOL_RAD)), len(errors))
    pe = np.concatenate([p for p, _ in ok])
    oe = np.concatenate([o for _, o in ok])
    return Metrics(len(ok) / len(errors), float(pe.mean() * 100), float(np.rad2deg(oe.mean())), len(errors))


def mean_std(values: list[float]) -> tuple[float, float]:
    """Mean and population standard deviation (0 for one value)."""
    a = np.asarray(values, dtype=float)
    return float(a.mean()), float(a.std())


def stat_cell(values: list[float], key: str) -> str:
    """`mean ± std` of `values` (already scaled: % or cm or degrees): PE at 0.01 cm, whose values here
    are fractions of a centimetre (0.37 against 0.43 would both read 0.4), the rest at 0.1."""
    return ("{:.2f} ± {:.2f}" if key == "PE_cm" else "{:.1f} ± {:.1f}").format(*mean_std(values))
