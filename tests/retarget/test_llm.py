"""The MLLM roles against a local mock of an OpenAI-compatible chat API."""

from __future__ import annotations

import json

import pytest

from tests.chat_mock import ChatMock
from tests.retarget.conftest import hand
from unibyd.human.synth.tasks import synthesize
from unibyd.retarget.llm import ChatClient, LLMError, llm_roles, parse_json_reply
from unibyd.retarget.pipeline import RetargetConfig, retarget_demo
from unibyd.retarget.prompts import JUDGE_PROMPT, MAPPING_PROMPT, VALIDATION_PROMPT


def _kind(text: str) -> str:
    """Which role asked: the mapper, the validator or the judge (by the paper's prompt it sends)."""
    if text.startswith(MAPPING_PROMPT[:200]):
        return "map"
    return "validate" if text.startswith(VALIDATION_PROMPT[:200]) else "judge"


@pytest.fixture()
def server():
    mock = ChatMock(route=_kind)
    yield mock
    mock.close()


MAPPING = json.dumps({"jaw_a": "thumb_tip", "jaw_b": "index_tip+middle_tip", "palm": "wrist"})


def test_parse_json_reply_is_robust() -> None:
    assert parse_json_reply('```json\n{"verdict": "GO"}\n```') == {"verdict": "GO"}
    assert parse_json_reply('Sure! Here it is: {"a": {"b": 1}} hope it helps') == {"a": {"b": 1}}
    with pytest.raises(ValueError):
        parse_json_reply("no json here {oops")


def test_llm_loop_regenerates_then_accepts(server) -> None:
    server.replies = {
        "map": [f"Here is the table:\n```json\n{MAPPING}\n```"],
        "validate": [
            "not json at all",
            json.dumps({"verdict": "GO", "reasoning_chain": "ok", "failed_check_type": "None"}),
        ],
        "judge": [
            json.dumps(
                {
                    "verdict": "REGENERATE",
                    "failed_criteria": ["Grasp Stability"],
                    "reasoning_summary": "Failure: resting.",
                }
            ),
            json.dumps({"verdict": "ACCEPT", "failed_criteria": ["None"], "reasoning_summary": "Success."}),
        ],
    }
    roles = llm_roles(ChatClient(server.url, model="mock-vl"))
    h = hand("parallel_gripper")
    _, report = retarget_demo(synthesize("lift", seed=0), {"right": h}, RetargetConfig(fps=10.0), roles=roles)
    r = report.hands[0]
    assert r.accepted is True and len(r.rounds) == 2
    assert list(r.rounds[0]["verdict"]["failed_criteria"]) == ["Grasp Stability"]
    assert json.loads(r.mapping)["mapping"]["tip_index"] == "index_tip+middle_tip"
    judged = [q for q in server.requests if q["messages"][0]["content"][0]["text"].startswith(JUDGE_PROMPT[:200])]
    assert len(judged) == 2 and all(q["model"] == "mock-vl" for q in judged)
    images = [p for p in judged[0]["messages"][0]["content"] if p["type"] == "image_url"]
    labels = [p["text"] for p in judged[0]["messages"][0]["content"] if p["type"] == "text"][1:]
    assert len(images) == 4 and all(p["image_url"]["url"].startswith("data:image/png;base64,") for p in images)
    assert labels == ["View: Front", "View: Back", "View: Left", "View: Right"]
    # the malformed validation reply was asked again, not taken as a verdict
    assert sum(q["messages"][0]["content"][0]["text"].startswith(VALIDATION_PROMPT[:200]) for q in server.requests) >= 2


def test_llm_that_never_answers_in_format_raises(server) -> None:
    server.replies = {"map": ["I cannot do that."], "validate": ["?"], "judge": ["?"]}
    roles = llm_roles(ChatClient(server.url, retries=2))
    with pytest.raises(LLMError, match="outside the required JSON"):
        retarget_demo(
            synthesize("lift", seed=0), {"right": hand("parallel_gripper")}, RetargetConfig(fps=10.0), roles=roles
        )


def test_unreachable_api_is_a_clear_error(monkeypatch) -> None:
    with pytest.raises(LLMError, match="failed"):
        ChatClient("http://127.0.0.1:9/v1", timeout_s=2).complete("hi")
    monkeypatch.delenv("UNIBYD_LLM_URL", raising=False)
    with pytest.raises(LLMError, match="UNIBYD_LLM_URL"):
        ChatClient.from_env(None, None)
