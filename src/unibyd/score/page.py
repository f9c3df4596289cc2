"""The rating page: a small local web server (standard library) that shows volunteers one rollout at
a time — its four frames, no method, run or success label — with the paper's evaluation focus and
scoring guide, and stores each 0-10 score in the `RatingStore`.

Routes: `GET /` (asks the rater's name), `GET /?rater=NAME` (the rater's next item, or a thank-you
page), `GET /frame/ITEM/K.png`, `POST /rate` (rater, item, score; then back to the next item).
Exports are not served (they name the runs): `unibyd rate export`.
"""

from __future__ import annotations

import html
import urllib.parse
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

from unibyd.score.prompt import AS_PROMPT
from unibyd.score.ratings import RatingError, RatingStore

_STYLE = """body{font-family:sans-serif;max-width:1100px;margin:1em auto;padding:0 1em;color:#222}
.frames{display:flex;gap:8px}.frames figure{margin:0;flex:1}.frames img{width:100%;border:1px solid #ccc}
figcaption{text-align:center;font-size:.9em}.scores label{margin-right:.8em}pre{white-space:pre-wrap;
background:#f6f6f6;padding:.6em;font-size:.85em}button{font-size:1.1em;margin-top:.6em}"""


def _guide() -> str:
    """The prompt's evaluation focus and scoring guide (not its role line or output format)."""
    body = AS_PROMPT.split("[EVALUATION FOCUS]", 1)[1].split("[OUTPUT FORMAT]", 1)[0]
    return html.escape("[EVALUATION FOCUS]" + body.rstrip())


def _page(title: str, body: str) -> bytes:
    return (
        f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{_STYLE}</style></head><body>{body}</body></html>"
    ).encode()


def ask_name() -> bytes:
    return _page(
        "AS rating",
        "<h1>Rate robot manipulation</h1><p>You will see short sequences of four frames of a robot hand "
        "manipulating an object, and score each from 0 to 10.</p><form method='get' action='/'>"
        "<label>Your name or initials: <input id='rater' name='rater' required></label> "
        "<button id='start' type='submit'>Start</button></form>",
    )


def item_page(store: RatingStore, rater: str) -> bytes:
    todo = store.pending(rater)
    r = html.escape(rater, quote=True)
    if not todo:
        n = len(store.items())
        return _page("Thank you", f"<h1 id='done'>Thank you, {r}</h1><p>You have rated all {n} sequences.</p>")
    item = todo[0]
    n = store.frame_count(item)
    figures = "".join(
        f"<figure><img src='/frame/{item}/{k}.png' alt='frame {k + 1}'><figcaption>{k + 1} of {n}</figcaption></figure>"
        for k in range(n)
    )
    radios = "".join(
        f"<label><input type='radio' name='score' value='{s}' id='score{s}' required>{s}</label>" for s in range(11)
    )
    done = len(store.items()) - len(todo)
    return _page(
        "AS rating",
        f"<h1>Sequence {done + 1} of {len(store.items())}</h1><div class='frames'>{figures}</div>"
        f"<pre>{_guide()}</pre><form method='post' action='/rate'>"
        f"<input type='hidden' name='rater' value='{r}'><input type='hidden' name='item' value='{item}'>"
        f"<div class='scores'>Score: {radios}</div><button id='submit' type='submit'>Submit score</button></form>",
    )


def make_server(store: RatingStore, host: str = "127.0.0.1", port: int = 8765) -> ThreadingHTTPServer:
    """The rating page's server (not yet serving: call `serve_forever`); port 0 picks a free one."""

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, format: str, *args: object) -> None:
            pass

        def _send(self, status: HTTPStatus, body: bytes, kind: str = "text/html; charset=utf-8") -> None:
            self.send_response(status)
            self.send_header("Content-Type", kind)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def do_GET(self) -> None:
            url = urllib.parse.urlsplit(self.path)
            parts = url.path.strip("/").split("/")
            if url.path == "/":
                rater = urllib.parse.parse_qs(url.query).get("rater", [""])[0].strip()
                self._send(HTTPStatus.OK, item_page(store, rater) if rater else ask_name())
            elif len(parts) == 3 and parts[0] == "frame" and parts[2].endswith(".png") and parts[2][:-4].isdigit():
                png = store.frame(parts[1], int(parts[2][:-4]))
                if png is None:
                    self._send(HTTPStatus.NOT_FOUND, b"no such frame", "text/plain")
                else:
                    self._send(HTTPStatus.OK, png, "image/png")
            else:
                self._send(HTTPStatus.NOT_FOUND, _page("Not found", "<p>Not found.</p>"))

        def do_POST(self) -> None:
            if self.path != "/rate":
                self._send(HTTPStatus.NOT_FOUND, _page("Not found", "<p>Not found.</p>"))
                return
            length = int(self.headers.get("Content-Length") or 0)
            form = urllib.parse.parse_qs(self.rfile.read(length).decode())
            rater = form.get("rater", [""])[0]
            try:
                store.rate(form.get("item", [""])[0], rater, float(form.get("score", ["nan"])[0]))
            except (RatingError, ValueError) as e:
                self._send(HTTPStatus.BAD_REQUEST, _page("Not stored", f"<p>Not stored: {html.escape(str(e))}</p>"))
                return
            self.send_response(HTTPStatus.SEE_OTHER)
            self.send_header("Location", "/?" + urllib.parse.urlencode({"rater": rater}))
            self.send_header("Content-Length", "0")
            self.end_headers()

    return ThreadingHTTPServer((host, port), Handler)
