"""`unibyd score` on a trained run: four frames of its rollout, AS missing without a model or ratings,
then the model's 10 scores pooled with a volunteer's; `unibyd rate export`."""

from __future__ import annotations

import json

import imageio.v3 as iio
import numpy as np
import pytest

from unibyd.score.ratings import RatingStore


def test_score_a_run(tiny_run, chat, tmp_path, monkeypatch, capsys) -> None:
    from unibyd.cli import main

    monkeypatch.delenv("UNIBYD_LLM_URL", raising=False)
    db = tmp_path / "ratings.sqlite"
    main(["score", "--run", str(tiny_run), "--checkpoint", "last", "--ratings", str(db)])
    assert "AS missing" in capsys.readouterr().out
    first = json.loads((tiny_run / "as.json").read_text())
    entry = first["tasks"][0]
    assert entry["AS"] is None and first["AS"] is None and entry["model"]["scores"] == []
    frames = [iio.imread(p) for p in entry["frames"]]
    assert len(frames) == 4 and all(f.shape == (384, 512, 3) for f in frames)
    assert not np.array_equal(frames[0], frames[-1])  # the episode moves
    store = RatingStore(db)
    assert store.items() == [entry["item"]] and store.frame_count(entry["item"]) == 4

    store.rate(entry["item"], "bob", 6.0)
    chat.replies = ["Score: 8/10\nExplanation: stable pinch."]
    main(["score", "--run", str(tiny_run), "--checkpoint", "last", "--ratings", str(db), "--llm-url", chat.url])
    scored = json.loads((tiny_run / "as.json").read_text())["tasks"][0]
    assert scored["model"]["scores"] == [8.0] * 10 and scored["human"]["scores"] == [6.0]
    assert scored["AS"] == pytest.approx((10 * 8.0 + 6.0) / 11)
    assert len(chat.requests) == 10

    store.rate(entry["item"], "cat", 2.0)
    main(["score", "--run", str(tiny_run), "--checkpoint", "last", "--ratings", str(db), "--llm-url", chat.url])
    again = json.loads((tiny_run / "as.json").read_text())["tasks"][0]
    assert len(chat.requests) == 10  # the model's scores of this checkpoint are kept, not asked again
    assert again["AS"] == pytest.approx((10 * 8.0 + 6.0 + 2.0) / 12)

    out = tmp_path / "ratings.json"
    main(["rate", "export", "--db", str(db), "--out", str(out)])
    rows = json.loads(out.read_text())
    assert sorted(r["rater"] for r in rows) == ["bob", "cat"] and str(tiny_run.resolve()) in rows[0]["label"]
