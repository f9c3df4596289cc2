"""The paper's table layout: metric rows per hand group, a column per method, best value in bold."""

from __future__ import annotations

import json
from pathlib import Path

from unibyd.bench.paper_tables import paper_tables
from unibyd.bench.report import write_report


def _row(task: str, group: str, method: str, seed: int, sr: float, pe: float = 1.0, **more: object) -> dict:
    return {"task": task, "group": group, "method": method, "seed": seed, "SR": sr, "PE_cm": pe, "OE_deg": 10.0,
            "AS": None, "mechanism": "m"} | more  # fmt: skip


ROWS = [
    _row("lift/panda", "2-finger", "base", 0, 0.5, 2.0),
    _row("pour/panda", "2-finger", "base", 0, 1.0, 2.0),  # seed 0: (50 + 100) / 2 = 75
    _row("lift/panda", "2-finger", "base", 1, 0.0, 3.0),  # seed 1: 0 -> 37.5 ± 37.5
    _row("lift/panda", "2-finger", "se", 0, 1.0, 0.5),
    _row("lift/panda", "2-finger", "unibyd", 0, 1.0, 0.4, AS=8.0),
    _row("lift/barrett", "3-finger", "base", 0, 0.2),
]


def test_table_2_has_a_block_per_group_a_column_per_method_and_the_best_in_bold() -> None:
    tables = paper_tables(ROWS)
    assert [stem for stem, *_ in tables] == ["table2"]  # Table 1: no baseline besides UniBYD ran
    _, title, header, body = tables[0]
    assert title.startswith("Table 2") and header == ["hand group", "metric", "base", "+SE", "UniBYD (ours)"]
    rows = {(g, metric): cells for g, metric, *cells in body}
    assert [k for k in rows] == [(g, m) for g in ("2-finger", "3-finger") for m in ("SR ↑ (%)", "PE ↓ (cm)",
                                                                                    "OE ↓ (°)", "AS ↑")]  # fmt: skip
    assert rows[("2-finger", "SR ↑ (%)")] == ["37.50 ± 37.50", "**100.00 ± 0.00**", "**100.00 ± 0.00**"]  # a tie
    assert rows[("2-finger", "PE ↓ (cm)")] == ["2.50 ± 0.50", "0.50 ± 0.00", "**0.40 ± 0.00**"]  # lowest is best
    assert rows[("2-finger", "AS ↑")] == ["—", "—", "8.00 ± 0.00"]  # one value: nothing to beat
    assert rows[("3-finger", "SR ↑ (%)")] == ["20.00 ± 0.00", "—", "—"]


def test_the_report_writes_each_paper_table_as_markdown_and_csv(tmp_path: Path) -> None:
    for r in [*ROWS, _row("lift/panda", "2-finger", "retarget", 0, 0.0)]:
        path = tmp_path / "runs" / r["task"].replace("/", "__") / r["method"] / f"seed{r['seed']}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(r))
    text = write_report(tmp_path).read_text()
    assert text.index("## Table 1") < text.index("## Table 2") < text.index("## Every method")
    assert "| hand group | metric | Retarget | UniBYD (ours) |" in text and "Appendix" not in text
    csv = (tmp_path / "results_table2.csv").read_text().splitlines()
    assert csv[0] == "hand group,metric,base,+SE,UniBYD (ours)" and len(csv) == 1 + 2 * 4
    assert not (tmp_path / "results_appendix.csv").exists()


def test_the_sensitivity_table_sets_each_hyperparameter_low_default_high() -> None:
    """T_decay at 0.5x (two seeds: 90 %, 100 %, one crossing 80 % at 2e5 steps) and UniBYD (100 %, at
    4e5 and 6e5 steps); no 1.5x run; T_early has no scaled run, so no row."""
    rows = [
        _row("lift/two", "5-finger two hands", "t_decay_x0.5", 0, 0.9, steps_to_sr=None),
        _row("lift/two", "5-finger two hands", "t_decay_x0.5", 1, 1.0, steps_to_sr=2e5),
        _row("lift/two", "5-finger two hands", "unibyd", 0, 1.0, steps_to_sr=4e5),
        _row("lift/two", "5-finger two hands", "unibyd", 1, 1.0, steps_to_sr=6e5),
        _row("lift/two", "5-finger two hands", "no_bound", 0, 0.5),
    ]
    tables = {stem: (title, header, body) for stem, title, header, body in paper_tables(rows)}
    assert list(tables) == ["appendix", "sensitivity"]
    _, header, body = tables["sensitivity"]
    assert header == ["hand group", "hyperparameter", "metric", "low (-50 %)", "default", "high (+50 %)"]
    assert body == [
        ["5-finger two hands", "SE decay horizon (T_decay)", "SR ↑ (%)", "95.00 ± 5.00", "**100.00 ± 0.00**", "—"],
        ["5-finger two hands", "SE decay horizon (T_decay)", "env steps to 80 % SR ↓", "2e+05 (1/2 runs)",
         "5e+05 (2/2 runs)", "—"],
    ]  # fmt: skip
    _, header, _ = tables["appendix"]
    assert header == ["hand group", "metric", "UniBYD (ours)", "no_bound"]
    assert "sensitivity" not in {stem for stem, *_ in paper_tables(ROWS)}
    alone = {stem: body for stem, _, _, body in paper_tables([_row("lift/two", "2-finger", "t_early_x1.5", 0, 0.7)])}
    assert alone["sensitivity"][0] == ["2-finger", "goal reward start epoch (T_early)", "SR ↑ (%)", "—", "—",
                                       "70.00 ± 0.00"]  # fmt: skip


def test_publish_copies_the_csvs_and_the_tables_without_figures(tmp_path: Path) -> None:
    """`unibyd bench report DIR --publish DEST`: what docs/results.md quotes, written by the tool; the
    entries' SR beside best.pt's (labelled), and a note that protocol-1 entries are not comparable."""
    from unibyd.bench.report import publish

    rows = [
        _row("lift/panda", "2-finger", "unibyd", 0, 0.9, protocol=2, selected={"epoch": 50, "SR": 1.0}),
        _row("lift/panda", "2-finger", "base", 0, 0.5),
    ]  # fmt: skip  (no protocol: an entry of protocol 1)
    for r in rows:
        path = tmp_path / "out" / "runs" / r["task"].replace("/", "__") / r["method"] / f"seed{r['seed']}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(r))
    report = write_report(tmp_path / "out")
    text = report.read_text()
    assert "1 of 2 entries were measured under an earlier evaluation protocol" in text
    assert "| lift/panda | unibyd | 1 | 90.0 ± 0.0 | 100.0 ± 0.0 | 50 | validation |" in text
    tables = publish(report, tmp_path / "docs")
    published = tables.read_text()
    assert (
        "![" not in published
        and "| lift/panda | unibyd | 1 | 90.0 ± 0.0 | 100.0 ± 0.0 | 50 | validation |" in published
    )
    csvs = sorted(p.name for p in (tmp_path / "docs").glob("*.csv"))
    assert csvs == sorted(p.name for p in (tmp_path / "out").glob("results*.csv")) and "results_selected.csv" in csvs
    entries = sorted(p.relative_to(tmp_path / "docs").as_posix() for p in (tmp_path / "docs").rglob("seed*.json"))
    assert entries == ["runs/lift__panda/base/seed0.json", "runs/lift__panda/unibyd/seed0.json"]
    assert json.loads((tmp_path / "docs" / entries[1]).read_text()) == rows[0]
