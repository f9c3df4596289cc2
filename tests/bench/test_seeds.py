"""The report's per-seed view: each seed's SR and the first epoch its periodic evaluation reached
80 %, how many seeds crossed, and the sweep's summed training time."""

from __future__ import annotations

import json
from pathlib import Path

from unibyd.bench.report import write_report
from unibyd.bench.seeds import compute_summary, first_crossing, seed_cell, seed_table


def _row(method: str, seed: int, sr: float, curve: list[float] | None, minutes: float = 0.0) -> dict:
    row = {"task": "lift/panda", "group": "2-finger", "method": method, "seed": seed, "SR": sr, "SR_2cm": sr / 2,
           "PE_cm": 1.0, "OE_deg": 10.0, "steps_to_sr": None, "mechanism": "m", "train_minutes": minutes}  # fmt: skip
    if curve is not None:
        row["curve"] = [{"epoch": 25 * (i + 1), "samples": 51200.0 * (i + 1), "time/elapsed": 60.0 * (i + 1), "eval/SR": v}
                       for i, v in enumerate(curve)]  # fmt: skip
    return row


def test_first_crossing_is_the_first_periodic_evaluation_at_80_percent() -> None:
    assert first_crossing(_row("gr", 0, 1.0, [0.1, 0.8, 0.5, 1.0])) == 50  # 0.8 counts, a later dip does not
    assert first_crossing(_row("gr", 0, 0.3, [0.1, 0.79])) is None
    assert first_crossing(_row("retarget", 0, 0.0, None)) is None


def test_an_extended_seed_shows_what_it_had_before() -> None:
    row = _row("gr", 0, 0.99, [0.1, 0.2, 0.9]) | {"epochs": 75, "extended_from": [{"SR": 0.25, "epochs": 50}]}
    assert seed_cell(row) == "99 (50), 75; 25 at 50 -> 75 ep"
    assert seed_cell(_row("gr", 0, 0.99, [0.1, 0.2, 0.9])) == "99 (50), 75"


def test_seed_table_gives_every_seed_and_the_count_that_crossed(tmp_path: Path) -> None:
    rows = [_row("gr", 1, 1.0, [0.2, 0.9], 20.0), _row("gr", 0, 0.25, [0.1, 0.5], 30.0),
            _row("base", 0, 1.0, [0.85], 10.0), _row("retarget", 1, 0.0, None)]  # fmt: skip
    header, body = seed_table(rows, ["lift/panda"], ["retarget", "base", "gr"])
    assert header == ["task", "method", "seed 0", "seed 1", "crossed 80 %"]
    assert body == [["lift/panda", "retarget", "—", "0 (0)", "—"],
                    ["lift/panda", "base", "100 (50), 25", "—", "1/1"],
                    ["lift/panda", "gr", "25 (12), never", "100 (50), 50", "1/2"]]  # fmt: skip
    assert compute_summary(rows) == "3 trained entries, 1.0 h of training in all (10.0-30.0 min each, 20.0 on average)."
    for r in rows:
        path = tmp_path / "runs" / "lift__panda" / r["method"] / f"seed{r['seed']}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(r))
    text = write_report(tmp_path).read_text()
    assert "| lift/panda | gr | 25 (12), never | 100 (50), 50 | 1/2 |" in text and "1.0 h of training" in text
    assert (tmp_path / "results_seeds.csv").read_text().splitlines()[0] == "task,method,seed 0,seed 1,crossed 80 %"
