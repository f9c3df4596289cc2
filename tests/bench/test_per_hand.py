"""The report's view of entries that train one policy across several hands: each hand's SR / PE / OE
per seed and over seeds, from the entry's `per_hand` or, for older entries, its run's `eval.json`."""

from __future__ import annotations

import json
from pathlib import Path

from unibyd.bench.per_hand import fill_per_hand, hand_results, hand_table
from unibyd.bench.report import load_rows, write_report

TASK = "lift/parallel_gripper+three_finger"


def _hand(name: str, sr: float, pe: float) -> dict:
    return {"task": f"lift/{name}", "SR": sr, "SR_2cm": sr / 2, "PE_cm": pe, "OE_deg": 10.0, "lasted": 1.0}


def _row(method: str, seed: int, gripper: float, three: float) -> dict:
    hands = [_hand("parallel_gripper_right", gripper, 1.0), _hand("three_finger_right", three, 2.0 + seed)]
    return {"task": TASK, "group": "mixed hands", "hand": "parallel_gripper+three_finger", "method": method,
            "seed": seed, "SR": (gripper + three) / 2, "SR_2cm": (gripper + three) / 4, "PE_cm": 1.0, "OE_deg": 10.0,
            "steps_to_sr": None, "mechanism": "m", "per_hand": hands}  # fmt: skip


def test_hand_table_gives_each_hand_per_seed_and_its_mean_and_std() -> None:
    rows = [_row("unibyd", 0, 1.0, 0.5), _row("unibyd", 1, 0.9, 0.0), _row("no_vmorph", 0, 0.8, 0.2)]
    header, body = hand_table(rows, ["unibyd", "no_vmorph"])
    assert header == ["task", "method", "hand", "seed 0", "seed 1", "SR [%]", "PE [cm]", "OE [deg]"]
    assert body == [
        [TASK, "unibyd", "parallel_gripper_right", "100 (50)", "90 (45)", "95.0 ± 5.0", "1.00 ± 0.00", "10.0 ± 0.0"],
        [TASK, "unibyd", "three_finger_right", "50 (25)", "0 (0)", "25.0 ± 25.0", "2.50 ± 0.50", "10.0 ± 0.0"],
        [TASK, "no_vmorph", "parallel_gripper_right", "80 (40)", "—", "80.0 ± 0.0", "1.00 ± 0.00", "10.0 ± 0.0"],
        [TASK, "no_vmorph", "three_finger_right", "20 (10)", "—", "20.0 ± 0.0", "2.00 ± 0.00", "10.0 ± 0.0"],
    ]
    one_hand = {k: v for k, v in rows[0].items() if k != "per_hand"}
    assert hand_table([one_hand], ["unibyd"])[1] == []


def test_hand_results_need_several_hands() -> None:
    summary = {"tasks": [_hand("a", 1.0, 1.0) | {"episodes": 100}, _hand("b", 0.0, 3.0)]}
    assert hand_results(summary) == [_hand("a", 1.0, 1.0), _hand("b", 0.0, 3.0)]  # only the summary's figures
    assert hand_results({"tasks": [_hand("a", 1.0, 1.0)]}) is None
    assert hand_results({}) is None


def test_older_entries_read_their_hands_from_the_run_folder_and_the_report_shows_them(tmp_path: Path) -> None:
    new, old = _row("unibyd", 0, 1.0, 0.5), _row("no_vmorph", 0, 0.8, 0.2)
    hands = old.pop("per_hand")
    for r in (new, old):
        path = tmp_path / "runs" / TASK.replace("/", "__") / r["method"] / "seed0.json"
        path.parent.mkdir(parents=True)
        path.write_text(json.dumps(r))
    (tmp_path / "runs" / TASK.replace("/", "__") / "no_vmorph" / "seed0").mkdir()
    (tmp_path / "runs" / TASK.replace("/", "__") / "no_vmorph" / "seed0" / "eval.json").write_text(
        json.dumps({"SR": old["SR"], "tasks": hands})
    )
    assert {r["method"]: r["per_hand"] for r in load_rows(tmp_path)} == {"unibyd": new["per_hand"], "no_vmorph": hands}
    text = write_report(tmp_path).read_text()
    assert "## Each hand of the mixed-hand entries" in text
    assert f"| {TASK} | no_vmorph | three_finger_right | 20 (10) | 20.0 ± 0.0 | 2.00 ± 0.00 | 10.0 ± 0.0 |" in text
    assert (tmp_path / "results_hands.csv").read_text().splitlines()[0].startswith("task,method,hand,seed 0")


def test_an_entry_of_one_hand_gets_no_hands(tmp_path: Path) -> None:
    row = {"hand": "parallel_gripper"}
    (tmp_path / "eval.json").write_text(json.dumps({"tasks": [_hand("a", 1.0, 1.0), _hand("b", 0.0, 1.0)]}))
    fill_per_hand(row, tmp_path)
    assert "per_hand" not in row
    mixed = {"hand": "a+b"}
    fill_per_hand(mixed, tmp_path / "missing")  # no run folder: nothing, no error
    assert "per_hand" not in mixed
