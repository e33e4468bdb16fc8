"""A scripted chat-completions server on 127.0.0.1 for tests (http.server in a thread).

Each request consumes the next scripted ``Reply``: an answer text (status 200), an HTTP error with
optional headers, or a delay longer than the client's timeout. After the script ends the server
answers ``fallback`` (default: HTTP 500). Received requests (headers and JSON bodies) are kept.
A ``responder`` (request body -> ``Reply``), when given, answers instead of the script: a scripted
model that answers what it is asked (e.g. per predicate under study) whatever the order.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any


@dataclass(frozen=True)
class Reply:
    text: str = ""
    status: int = 200
    headers: dict[str, str] = field(default_factory=dict)
    delay_s: float = 0.0
    usage: bool = True
    finish_reason: str = "stop"


class FakeChatServer:
    def __init__(self, script: Iterable[Reply] = (), fallback: Reply | None = None,
                 responder: Callable[[dict[str, Any]], Reply] | None = None) -> None:
        self.script = list(script)
        self.responder = responder
        self.fallback = fallback or Reply(status=500, text="scripted failure")
        self.requests: list[dict[str, Any]] = []
        self._lock = threading.Lock()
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
                    time.sleep(reply.delay_s)
                if reply.status != 200:
                    data = json.dumps({"error": {"message": reply.text}}).encode()
                else:
                    out: dict[str, Any] = {"id": "x", "object": "chat.completion", "model": body.get("model", ""),
                                           "choices": [{"index": 0, "finish_reason": reply.finish_reason,
                                                        "message": {"role": "assistant", "content": reply.text}}]}
                    if reply.usage:
                        out["usage"] = {"prompt_tokens": 11, "completion_tokens": 7, "total_tokens": 18}
                    data = json.dumps(out).encode()
                try:
                    self.send_response(reply.status)
                    for k, v in reply.headers.items():
                        self.send_header(k, v)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(data)))
                    self.end_headers()
                    self.wfile.write(data)
                except (BrokenPipeError, ConnectionResetError):  # the client timed out and left
                    pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        self.thread = threading.Thread(target=self.httpd.serve_forever, kwargs={"poll_interval": 0.02},
                                       daemon=True)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.httpd.server_address[1]}/v1"

    def __enter__(self) -> FakeChatServer:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
        self.thread.join(timeout=5)
