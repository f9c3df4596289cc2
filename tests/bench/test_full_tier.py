"""One CSV row per entry, and the per-group SR beside the paper's Table 1 / 2 with its bar."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from unibyd.bench.full_tier import ENTRY_COLUMNS, PAPER_SR, paper_sr_table
from unibyd.bench.report import write_report


def _row(task: str, group: str, method: str, seed: int, sr: float, **more: object) -> dict:
    return {"protocol": 2, "task": task, "category": task.split("/")[0], "group": group, "hand": task.split("/")[1],
            "method": method, "seed": seed, "SR": sr, "SR_2cm": sr / 2, "PE_cm": 1.0, "OE_deg": 10.0,
            "env_steps": 6400.0, "seconds": 90.0, "trials": 1000, "AS": None, "mechanism": "m"} | more  # fmt: skip


ROWS = [
    # 2-finger: UniBYD seed 0 (0.9 + 0.7) / 2 = 80 %, seed 1 76 % -> 78.0 ± 2.0, below the paper's 78.13
    _row("lift/panda", "2-finger", "unibyd", 0, 0.9),
    _row("pass/panda", "2-finger", "unibyd", 0, 0.7),
    _row("lift/panda", "2-finger", "unibyd", 1, 0.76),
    _row("lift/panda", "2-finger", "retarget", 0, 0.1),
    _row("lift/panda", "2-finger", "base", 0, 0.2),
    # 5-finger: UniBYD 90 % above the paper's 85.67, above retarget 0 % and base 50 %
    _row("lift/inspire", "5-finger", "unibyd", 0, 0.9),
    _row("lift/inspire", "5-finger", "retarget", 0, 0.0),
    {k: v for k, v in _row("lift/inspire", "5-finger", "base", 0, 0.5).items() if k not in ("SR_2cm", "seconds")},
    # 3-finger: UniBYD 75 % above the paper's 71.81 but not above base's 80 %
    _row("lift/barrett", "3-finger", "unibyd", 0, 0.75),
    _row("lift/barrett", "3-finger", "retarget", 0, 0.0),
    _row("lift/barrett", "3-finger", "base", 0, 0.8),
    _row("lift/allegro", "4-finger", "unibyd", 0, 1.0),  # no paper figure: not in the comparison
]


def test_the_comparison_puts_each_paper_group_beside_the_papers_sr_and_checks_its_bar() -> None:
    table = paper_sr_table(ROWS)
    assert table is not None
    header, body = table
    assert header[:3] == ["hand group", "paper: UniBYD", "UniBYD (ours) measured"] and header[-1] == "bar"
    rows = {line[0]: dict(zip(header, line, strict=True)) for line in body}
    assert list(rows) == ["2-finger", "3-finger", "5-finger"]  # the paper's order; no 4-finger, no two-hand run
    two = rows["2-finger"]
    assert two["paper: UniBYD"] == "78.13" and two["paper: Retarget"] == "12.27" and two["paper: base"] == "24.94"
    assert two["UniBYD (ours) measured"] == "78.0 ± 2.0 (2 seeds)"
    assert two["UniBYD (paper's method) measured"] == "—"
    assert two["Retarget measured"] == "10.0 ± 0.0 (1 seeds)" and two["base measured"] == "20.0 ± 0.0 (1 seeds)"
    assert two["bar"] == "not met (below the paper's 78.13)"
    assert rows["5-finger"]["bar"] == "met"
    assert rows["3-finger"]["bar"] == "not met (not above base)"
    assert PAPER_SR["5-finger two hands"] == {"unibyd": 57.67, "retarget": 2.10, "base": 33.46}


def test_without_a_base_run_the_bar_cannot_be_called_met() -> None:
    rows = [r for r in ROWS if r["group"] == "5-finger" and r["method"] != "base"]
    table = paper_sr_table(rows)
    assert table is not None and table[1][0][-1] == "—"
    assert paper_sr_table([r for r in ROWS if r["group"] == "4-finger"]) is None


def test_the_report_writes_one_csv_row_per_entry(tmp_path: Path) -> None:
    for r in ROWS:
        path = tmp_path / "runs" / r["task"].replace("/", "__") / r["method"] / f"seed{r['seed']}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(r))
    text = write_report(tmp_path).read_text()
    assert "## SR [%] per hand group beside the paper's" in text
    with open(tmp_path / "results_entries.csv") as f:
        lines = list(csv.DictReader(f))
    assert len(lines) == len(ROWS) and tuple(lines[0]) == ENTRY_COLUMNS
    first = lines[0]  # the 2-finger group first, its tasks in order, methods in the registry's order
    assert (first["task"], first["method"], first["seed"]) == ("lift/panda", "retarget", "0")
    assert first["category"] == "lift" and first["hand"] == "panda" and first["group"] == "2-finger"
    assert (first["sr"], first["sr_2cm"], first["pe_cm"], first["oe_deg"]) == ("0.1", "0.05", "1", "10")
    assert (first["env_steps"], first["minutes"], first["protocol"], first["trials"]) == ("6400", "1.5", "2", "1000")
    base5 = next(r for r in lines if (r["task"], r["method"]) == ("lift/inspire", "base"))
    assert base5["sr_2cm"] == "" and base5["minutes"] == ""  # an older JSON's missing values stay empty, never 0
    assert (tmp_path / "results_paper_sr.csv").read_text().splitlines()[0].startswith("hand group,paper: UniBYD")
    assert [r["group"] for r in lines][-1] == "4-finger"
