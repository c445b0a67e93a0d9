"""The ASGI guard in front of the app: bearer token, body size and stall limits, metrics and the access log."""

from __future__ import annotations

import asyncio
import hmac
import json
import logging
import time

from grm.serve.metrics import Metrics

access_log = logging.getLogger("grm.serve.access")
OPEN_PATHS = ("/health",)  # answered without a token (load balancers)


async def send_json(send, status: int, body: dict) -> None:
    data = json.dumps(body).encode()
    headers = [(b"content-type", b"application/json"), (b"content-length", str(len(data)).encode())]
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": data})


class Guard:
    """Refuses what the app should never see and records every answer (status, latency) once."""

    def __init__(self, app, metrics: Metrics, token: str | None, max_bytes: int, body_timeout_s: float):
        self.app, self.metrics, self.token = app, metrics, token
        self.max_bytes, self.body_timeout = max_bytes, body_timeout_s

    def _authorised(self, scope) -> bool:
        if self.token is None or scope["path"] in OPEN_PATHS:
            return True
        header = dict(scope["headers"]).get(b"authorization", b"").decode("latin-1")
        return hmac.compare_digest(header.removeprefix("Bearer ").encode(), self.token.encode())

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        started, status, refused = time.perf_counter(), [500], [None]

        async def recorded_send(message):
            if message["type"] == "http.response.start":
                status[0] = message["status"]
            await send(message)

        async def guarded_send(message):
            if refused[0] is None:
                return await recorded_send(message)
            if message["type"] == "http.response.start":  # the app's answer to a truncated body is replaced
                await send_json(recorded_send, *refused[0])

        received = 0

        async def guarded_receive():
            nonlocal received
            try:
                message = await asyncio.wait_for(receive(), self.body_timeout)
            except TimeoutError:
                refused[0] = (408, {"error": f"the request body stalled for {self.body_timeout} s", "field": "body"})
                return {"type": "http.request", "body": b"", "more_body": False}
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > self.max_bytes:
                    refused[0] = (413, _too_large(self.max_bytes))
                    return {"type": "http.request", "body": b"", "more_body": False}
            return message

        length = dict(scope["headers"]).get(b"content-length")
        try:
            if not self._authorised(scope):
                await send_json(recorded_send, 401, {"error": "send the server's token: Authorization: Bearer TOKEN",
                                                     "field": "authorization"})  # fmt: skip
            elif length is not None and (not length.isdigit() or int(length) > self.max_bytes):
                await send_json(recorded_send, 413, _too_large(self.max_bytes))
            else:
                await self.app(scope, guarded_receive, guarded_send)
        finally:
            elapsed = time.perf_counter() - started
            name = _route(scope["path"])
            self.metrics.requests[(name, status[0])] += 1
            self.metrics.latency.observe(elapsed)
            peer = "{}:{}".format(*(scope.get("client") or ("", 0)))
            entry = {"method": scope["method"], "path": scope["path"], "status": status[0],
                     "ms": round(elapsed * 1000, 2), "client": peer}  # fmt: skip
            access_log.info(json.dumps(entry))


def _route(path: str) -> str:
    parts = path.split("/")
    if len(parts) > 2 and parts[1] == "sessions":
        parts[2] = "{id}"  # one metric per route, not per session
    return "/".join(parts)


def _too_large(limit: int) -> dict:
    return {"error": f"the request is over {limit} bytes: send fewer frames per request (or raise "
                     "--max-request-bytes)", "field": "body"}  # fmt: skip
