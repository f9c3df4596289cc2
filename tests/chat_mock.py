"""A local mock of an OpenAI-compatible chat-completions API for the tests of the model providers
(the retargeting loop's LLM roles, the AS scorer): no model is reachable from CI."""

from __future__ import annotations

import json
import threading
from collections.abc import Callable
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer


class ChatMock:
    """Serves `url` (…/v1) on a free local port. Each request is answered with the next reply of a
    queue: `replies` a list (one queue), or a dict of queues picked by `route(first text of the
    message)`; a queue's last reply repeats. Every request body is kept in `requests`."""

    def __init__(self, route: Callable[[str], str] | None = None) -> None:
        self.replies: list[str] | dict[str, list[str]] = ["Score: 5/10"]
        self.requests: list[dict] = []
        self.route = route
        mock = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                mock.requests.append(body)
                queue = mock.replies
                if isinstance(queue, dict):
                    assert mock.route is not None, "a dict of reply queues needs a route"
                    queue = queue[mock.route(body["messages"][0]["content"][0]["text"])]
                answer = queue.pop(0) if len(queue) > 1 else queue[0]
                payload = json.dumps({"choices": [{"message": {"role": "assistant", "content": answer}}]}).encode()
                self.send_response(200)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(payload)))
                self.end_headers()
                self.wfile.write(payload)

            def log_message(self, format: str, *args: object) -> None:
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}/v1"
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()
