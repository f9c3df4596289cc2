"""`unibyd bench` from the command line: a sweep of chosen seeds, its JSONs and report."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from unibyd.cli import main


def test_first_seed_adds_later_seeds_to_a_folder(tmp_path: Path) -> None:
    """`--seeds 2 --first-seed 3`: seeds 3 and 4, nothing else (the Retarget entry trains nothing, so
    this runs in seconds); `--extend` leaves a replay as it is; a negative first seed is refused by name."""
    main(["bench", "--tier", "smoke", "--methods", "retarget", "--seeds", "2", "--first-seed", "3",
          "--out", str(tmp_path)])  # fmt: skip
    (entry,) = (tmp_path / "runs").iterdir()
    assert sorted(p.name for p in (entry / "retarget").glob("*.json")) == ["seed3.json", "seed4.json"]
    assert [json.loads((entry / "retarget" / f"seed{s}.json").read_text())["seed"] for s in (3, 4)] == [3, 4]
    assert "| seed 3 | seed 4 |" in (tmp_path / "results.md").read_text()
    stamp = (entry / "retarget" / "seed3.json").stat().st_mtime_ns
    main(["bench", "--tier", "smoke", "--methods", "retarget", "--seeds", "1", "--first-seed", "3", "--extend",
          "--max-epochs", "200", "--out", str(tmp_path)])  # fmt: skip
    assert (entry / "retarget" / "seed3.json").stat().st_mtime_ns == stamp  # a replay has nothing to extend
    with pytest.raises(SystemExit, match="--first-seed"):
        main(["bench", "--tier", "smoke", "--methods", "retarget", "--first-seed", "-1", "--out", str(tmp_path)])
