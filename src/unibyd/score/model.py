"""The model's part of AS: the paper's prompt and the four frames sent `asks` times (the paper: 10)
to an OpenAI-compatible multimodal chat API (`unibyd.chat.ChatClient`), each reply parsed for its
`Score: X/10`. A reply without one (or with a score outside 0-10) is rejected and asked again, up to
the client's `retries`; then the scoring fails with `LLMError` — a score is never made up.

The asks are samples of the model's judgement: sampled at `temperature` 1.0 by default (the paper
does not give one; at 0 the ten answers of most APIs are one answer ten times).
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import numpy as np

from unibyd.chat import ChatClient, LLMError
from unibyd.score.prompt import AS_PROMPT

_SCORE = re.compile(
    r"score\W{0,6}?(?:is\s+)?(\d+(?:\.\d+)?)\s*(?:/|out\s+of)\s*10(?:\.0)?\b",
    re.IGNORECASE,
)


def parse_score(text: str) -> float:
    """The score of a reply: the first `Score: X/10` (also `**Score:** 7.5 / 10`, `score: 7 out of 10`,
    any case); `ValueError` when there is none or it is outside [0, 10]."""
    m = _SCORE.search(text)
    if m is None:
        raise ValueError(f"no 'Score: X/10' in the reply: {text[:120]!r}")
    value = float(m.group(1))
    if not 0.0 <= value <= 10.0:
        raise ValueError(f"score {value} outside 0-10")
    return value


def frame_labels(n: int) -> list[str]:
    return [f"{k + 1} of {n} (sequential)" for k in range(n)]


def ask_score(client: ChatClient, frames: Sequence[np.ndarray]) -> tuple[float, str]:
    """One score and its reply: asked until a reply parses (at most `client.retries` times)."""
    last = ""
    for _ in range(max(1, client.retries)):
        last = client.complete(AS_PROMPT, list(zip(frame_labels(len(frames)), frames, strict=True)))
        try:
            return parse_score(last), last
        except ValueError:
            continue
    raise LLMError(f"the model kept answering without a 'Score: X/10' ({client.retries} tries); last: {last[:200]!r}")


def model_scores(client: ChatClient, frames: Sequence[np.ndarray], asks: int = 10) -> tuple[list[float], list[str]]:
    """`asks` scores of the same frames, and the replies they came from."""
    scores, replies = [], []
    for _ in range(asks):
        s, r = ask_score(client, frames)
        scores.append(s)
        replies.append(r)
    return scores, replies
