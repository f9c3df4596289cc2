"""Fixtures for the AS tests: a local mock of an OpenAI-compatible chat API answering from a queue,
and the tiny trained run."""

from __future__ import annotations

import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from tests.deploy.conftest import tiny_run  # noqa: F401  (fixture)
from tests.rl.conftest import lift_file  # noqa: F401  (fixture)


class ChatMock:
    """Answers each chat request with the next of `replies` (the last one repeats); keeps the requests."""

    def __init__(self) -> None:
        self.replies: list[str] = ["Score: 5/10"]
        self.requests: list[dict] = []
        mock = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:
                mock.requests.append(json.loads(self.rfile.read(int(self.headers["Content-Length"]))))
                answer = mock.replies.pop(0) if len(mock.replies) > 1 else mock.replies[0]
                body = json.dumps({"choices": [{"message": {"role": "assistant", "content": answer}}]}).encode()
                self.send_response(200)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, format: str, *args: object) -> None:
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}/v1"
        threading.Thread(target=self.server.serve_forever, daemon=True).start()


@pytest.fixture()
def chat():
    mock = ChatMock()
    yield mock
    mock.server.shutdown()
