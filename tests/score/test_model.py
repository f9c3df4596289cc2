"""The model's part of AS: the paper's prompt and four frames per ask, `Score: X/10` parsed robustly,
malformed answers asked again and never turned into a number; AS the pooled mean."""

from __future__ import annotations

import base64

import numpy as np
import pytest

from unibyd.chat import ChatClient, LLMError
from unibyd.score.adaptation import adaptation_score
from unibyd.score.model import model_scores, parse_score
from unibyd.score.prompt import AS_PROMPT


@pytest.mark.parametrize(
    ("reply", "score"),
    [
        ("Score: 7/10\nExplanation: a clean parallel pinch.", 7.0),
        ("**Score:** 7.5 / 10\n**Explanation:** ...", 7.5),
        ("After looking closely, my score: 8 out of 10.", 8.0),
        ("SCORE: 10/10", 10.0),
        ("Score: 0/10 - the object is dropped", 0.0),
    ],
)
def test_scores_are_parsed(reply: str, score: float) -> None:
    assert parse_score(reply) == score


@pytest.mark.parametrize("reply", ["Score: X/10", "Score: 11/10", "I would give it a 7.", "Score: 7/100", ""])
def test_malformed_scores_are_rejected(reply: str) -> None:
    with pytest.raises(ValueError):
        parse_score(reply)


FRAMES = [np.full((24, 32, 3), 40 * k, dtype=np.uint8) for k in range(4)]


def test_each_ask_sends_the_prompt_and_the_four_frames_and_retries_malformed_answers(chat) -> None:
    chat.replies = ["Let me think.", "Score: 6/10\nExplanation: ok", "**Score:** 8/10", "Score: 7 out of 10"]
    client = ChatClient(chat.url, "mock-vl", temperature=1.0)
    scores, replies = model_scores(client, FRAMES, asks=3)
    assert scores == [6.0, 8.0, 7.0] and replies[0].startswith("Score: 6/10")
    assert len(chat.requests) == 4  # the first answer had no score and was asked again
    for req in chat.requests:
        assert req["model"] == "mock-vl" and req["temperature"] == 1.0
        content = req["messages"][0]["content"]
        assert content[0] == {"type": "text", "text": AS_PROMPT}
        images = [c["image_url"]["url"] for c in content if c["type"] == "image_url"]
        assert len(images) == 4 and all(u.startswith("data:image/png;base64,") for u in images)
        assert base64.b64decode(images[0].split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_model_that_never_gives_a_score_fails_loudly(chat) -> None:
    chat.replies = ["I cannot rate robots."]
    with pytest.raises(LLMError, match="Score: X/10"):
        model_scores(ChatClient(chat.url, "mock-vl", retries=2), FRAMES, asks=1)
    assert len(chat.requests) == 2


def test_as_is_the_pooled_mean_and_missing_without_scores() -> None:
    assert adaptation_score([6.0, 8.0], [5.0, 7.0, 9.0]) == pytest.approx(7.0)
    assert adaptation_score([10.0] * 10, [0.0]) == pytest.approx(100.0 / 11)  # pooled, not mean of means
    assert adaptation_score([], [4.0]) == 4.0
    assert adaptation_score([], []) is None


def test_the_prompt_is_the_papers() -> None:
    """Spot checks against the paper's appendix text."""
    assert AS_PROMPT.startswith(
        "[TASK]\n\nYou are an expert in dexterous robotic manipulation and embodiment adaptation."
    )
    for line in (
        "Give a single numerical score from 0 to 10, where:",
        "- 9-10: The manipulation is excellently adapted to the hardware, showing highly efficient, natural, and optimal control.",
        "Does the sequence demonstrate coordinated control and realistic grasp transitions?",
    ):
        assert line in AS_PROMPT
    assert AS_PROMPT.rstrip().endswith(
        "[OUTPUT FORMAT]\nScore: X/10\nExplanation: [Brief, objective\nreasoning focusing on\nadaptation and quality]"
    )
