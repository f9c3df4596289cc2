"""A minimal OpenAI-compatible chat-completions client (Gemini's OpenAI endpoint, OpenAI, vLLM serving
Qwen-VL, ...), with images as PNG data URLs: what the retargeting loop's multimodal judge and the
Adaptation Score's scorer speak. Standard library only: `urllib`, `json`, `base64`.

Configuration: `ChatClient.from_env(url, model)`; `$UNIBYD_LLM_URL` (base URL, ending before
`/chat/completions`), `$UNIBYD_LLM_MODEL` (default `gemini-2.5-pro`), `$UNIBYD_LLM_API_KEY`.
"""

from __future__ import annotations

import base64
import dataclasses
import io
import json
import os
import re
import urllib.error
import urllib.request
from collections.abc import Sequence
from typing import Any

import numpy as np

from unibyd.errors import UniBYDError

DEFAULT_MODEL = "gemini-2.5-pro"


class LLMError(UniBYDError, RuntimeError):
    """The model could not be reached or kept answering outside the required format."""


@dataclasses.dataclass
class ChatClient:
    """A minimal OpenAI-compatible chat client."""

    base_url: str
    model: str = DEFAULT_MODEL
    api_key: str | None = None
    timeout_s: float = 120.0
    retries: int = 3
    temperature: float = 0.0

    @classmethod
    def from_env(cls, url: str | None = None, model: str | None = None) -> ChatClient:
        base = url or os.environ.get("UNIBYD_LLM_URL")
        if not base:
            raise LLMError("no chat API given: pass --llm-url or set UNIBYD_LLM_URL (e.g. http://localhost:8000/v1)")
        return cls(
            base.rstrip("/"),
            model or os.environ.get("UNIBYD_LLM_MODEL", DEFAULT_MODEL),
            os.environ.get("UNIBYD_LLM_API_KEY"),
        )

    def complete(self, text: str, images: Sequence[tuple[str, np.ndarray]] = ()) -> str:
        """The model's reply to one user message of `text` and labelled RGB `images`."""
        content: list[dict[str, Any]] = [{"type": "text", "text": text}]
        for label, image in images:
            content.append({"type": "text", "text": f"View: {label}"})
            content.append({"type": "image_url", "image_url": {"url": png_data_url(image)}})
        body = json.dumps(
            {"model": self.model, "temperature": self.temperature, "messages": [{"role": "user", "content": content}]}
        ).encode()
        headers = {"Content-Type": "application/json"}
        if self.api_key:
            headers["Authorization"] = f"Bearer {self.api_key}"
        req = urllib.request.Request(f"{self.base_url}/chat/completions", data=body, headers=headers, method="POST")
        try:
            with urllib.request.urlopen(req, timeout=self.timeout_s) as resp:
                reply = json.loads(resp.read().decode())
        except (urllib.error.URLError, TimeoutError, json.JSONDecodeError) as e:
            raise LLMError(f"chat API at {self.base_url} failed: {e}") from None
        try:
            return str(reply["choices"][0]["message"]["content"])
        except (KeyError, IndexError, TypeError):
            raise LLMError(
                f"chat API at {self.base_url} answered without choices[0].message.content: {str(reply)[:200]}"
            ) from None

    def ask_json(
        self, text: str, required: dict[str, set[str] | None], images: Sequence[tuple[str, np.ndarray]] = ()
    ) -> dict[str, Any]:
        """Ask until the reply parses as a JSON object with the `required` keys (and allowed values)."""
        last = ""
        for _ in range(max(1, self.retries)):
            last = self.complete(text, images)
            try:
                obj = parse_json_reply(last)
            except ValueError:
                continue
            if all(k in obj and (allowed is None or str(obj[k]) in allowed) for k, allowed in required.items()):
                return obj
        raise LLMError(
            f"the model kept answering outside the required JSON ({sorted(required)}); last reply: {last[:300]!r}"
        )


def parse_json_reply(text: str) -> dict[str, Any]:
    """The first JSON object in a reply (code fences and surrounding prose allowed)."""
    fenced = re.search(r"```(?:json)?\s*(\{.*?\})\s*```", text, re.S)
    candidates = [fenced.group(1)] if fenced else []
    start = text.find("{")
    while start >= 0:
        depth = 0
        for i in range(start, len(text)):
            depth += {"{": 1, "}": -1}.get(text[i], 0)
            if depth == 0:
                candidates.append(text[start : i + 1])
                break
        start = text.find("{", start + 1)
    for cand in candidates:
        try:
            obj = json.loads(cand)
        except json.JSONDecodeError:
            continue
        if isinstance(obj, dict):
            return obj
    raise ValueError("no JSON object in the reply")


def png_data_url(image: np.ndarray) -> str:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.asarray(image, dtype=np.uint8)).save(buf, format="PNG")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()
