"""A scripted chat-completions server on 127.0.0.1 for tests (http.server in a thread).

Each request consumes the next scripted ``Reply``: an answer text (status 200), an HTTP error with
optional headers, or a delay longer than the client's timeout. After the script ends the server
answers ``fallback`` (default: HTTP 500). Received requests (headers and JSON bodies) are kept.
A ``responder`` (request body -> ``Reply``), when given, answers instead of the script: a scripted
model that answers what it is asked (e.g. per predicate under study) whatever the order.

Misbehaviours, per reply: ``trickle_s`` (the body one byte at a time, this many seconds apart),
``raw`` (this body instead of a chat-completions answer: broken JSON, an HTML page),
``huge`` (an answer of this many bytes, streamed without building it, with or without a
``Content-Length``), ``usage`` (a usage object of your own, e.g. with non-integer counts),
``message`` (the ``choices[0].message`` object as given), ``close_after`` (the connection is closed
after this many body bytes). Every loop here is bounded by its body's length and stops when the
server shuts down or the client leaves.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

DEFAULT_USAGE = {"prompt_tokens": 11, "completion_tokens": 7, "total_tokens": 18}


@dataclass(frozen=True)
class Reply:
    text: str = ""
    status: int = 200
    headers: dict[str, str] = field(default_factory=dict)
    delay_s: float = 0.0
    usage: Any = True  # True: DEFAULT_USAGE; False: none; anything else: sent as is
    finish_reason: Any = "stop"
    trickle_s: float = 0.0
    raw: bytes | None = None
    content_type: str = "application/json"
    huge: int = 0
    declare_length: bool = True
    message: Any = None
    close_after: int | None = None


class FakeChatServer:
    def __init__(self, script: Iterable[Reply] = (), fallback: Reply | None = None,
                 responder: Callable[[dict[str, Any]], Reply] | None = None, port: int = 0) -> None:
        self.script = list(script)
        self.responder = responder
        self.fallback = fallback or Reply(status=500, text="scripted failure")
        self.requests: list[dict[str, Any]] = []
        self._lock = threading.Lock()
        self.stopping = threading.Event()
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args: Any) -> None:
                pass

            def do_POST(self) -> None:
                n = int(self.headers.get("Content-Length", "0"))
                body = json.loads(self.rfile.read(n) or b"{}")
                with server._lock:
                    server.requests.append({"path": self.path, "headers": dict(self.headers), "body": body})
                    if server.responder is not None:
                        reply = server.responder(body)
                    else:
                        reply = server.script.pop(0) if server.script else server.fallback
                if reply.delay_s:
                    server.stopping.wait(reply.delay_s)
                try:
                    if reply.huge:
                        self._send_huge(reply, body)
                    else:
                        self._send(reply, server.body_of(reply, body))
                except (BrokenPipeError, ConnectionResetError):  # the client timed out and left
                    pass

            def _head(self, reply: Reply, length: int | None) -> None:
                self.send_response(reply.status)
                for k, v in reply.headers.items():
                    self.send_header(k, v)
                self.send_header("Content-Type", reply.content_type)
                if length is not None:
                    self.send_header("Content-Length", str(length))
                else:
                    self.send_header("Connection", "close")
                    self.close_connection = True
                self.end_headers()

            def _send(self, reply: Reply, data: bytes) -> None:
                self._head(reply, len(data))
                if reply.close_after is not None:
                    self.wfile.write(data[: reply.close_after])
                    self.wfile.flush()
                    self.close_connection = True
                    return
                if not reply.trickle_s:
                    self.wfile.write(data)
                    return
                for i in range(len(data)):  # bounded by the body; stops with the server or the client
                    if server.stopping.wait(reply.trickle_s):
                        return
                    self.wfile.write(data[i:i + 1])
                    self.wfile.flush()

            def _send_huge(self, reply: Reply, body: dict[str, Any]) -> None:
                """A valid answer of ``reply.huge`` bytes, written in 64 KiB pieces."""
                head = json.dumps({"id": "x", "object": "chat.completion", "model": body.get("model", ""),
                                   "choices": [{"index": 0, "finish_reason": "stop",
                                                "message": {"role": "assistant", "content": "#"}}]})
                pre, post = head.split('"#"')
                pre, post = pre + '"', '"' + post
                fill = reply.huge - len(pre) - len(post)
                self._head(reply, reply.huge if reply.declare_length else None)
                self.wfile.write(pre.encode())
                piece = b"(" * 65536
                left = fill
                while left > 0 and not server.stopping.is_set():
                    self.wfile.write(piece[: min(left, len(piece))])
                    left -= len(piece)
                self.wfile.write(post.encode())

        self.httpd = ThreadingHTTPServer(("127.0.0.1", port), Handler)
        self.httpd.daemon_threads = True
        self.thread = threading.Thread(target=self.httpd.serve_forever, kwargs={"poll_interval": 0.02},
                                       daemon=True)

    @staticmethod
    def body_of(reply: Reply, request: dict[str, Any]) -> bytes:
        if reply.raw is not None:
            return reply.raw
        if reply.status != 200:
            return json.dumps({"error": {"message": reply.text}}).encode()
        message = reply.message if reply.message is not None else {"role": "assistant", "content": reply.text}
        out: dict[str, Any] = {"id": "x", "object": "chat.completion", "model": request.get("model", ""),
                               "choices": [{"index": 0, "finish_reason": reply.finish_reason, "message": message}]}
        if reply.usage is True:
            out["usage"] = DEFAULT_USAGE
        elif reply.usage is not False:
            out["usage"] = reply.usage
        return json.dumps(out).encode()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.httpd.server_address[1]}/v1"

    def __enter__(self) -> FakeChatServer:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stopping.set()
        self.httpd.shutdown()
        self.httpd.server_close()
        self.thread.join(timeout=5)
