"""The options of `grm serve` (light: no web framework import)."""

from __future__ import annotations

import os
from dataclasses import dataclass

from grm.cli_options import option
from grm.loopback import is_loopback

TOKEN_VARIABLE = "GRM_SERVE_TOKEN"


@dataclass(frozen=True)
class ServeConfig:
    host: str = option("127.0.0.1", help="Address to listen on; any other than loopback needs --token.")
    port: int = option(8000, min=0, max=65535, help="Port to listen on.")
    token: str | None = option(None, help=f"Require `Authorization: Bearer TOKEN` (default: ${TOKEN_VARIABLE}).")
    insecure_bind: bool = option(False, help="Allow a non-loopback --host without a token.")
    max_batch: int = option(256, min=1, help="A model batch closes once it holds this many hops.")
    max_wait_ms: float = option(5.0, min=0, help="How long a batch waits for more requests after its first, ms.")
    max_request_bytes: int = option(64 << 20, min=1024, help="Largest request body, bytes.")
    max_frames: int = option(2048, min=1, help="Most frames (or stepped environments) in one request.")
    max_sessions: int = option(1024, min=1, help="Most open sessions; idle ones expire.")
    max_envs: int = option(256, min=1, help="Most environments in one session.")
    session_idle_s: float = option(600.0, min=1, help="A session unused this long is deleted, seconds.")
    body_timeout_s: float = option(30.0, min=0.1, help="A request body that stalls this long is refused, seconds.")

    def __post_init__(self) -> None:
        if self.token is None and os.environ.get(TOKEN_VARIABLE):
            object.__setattr__(self, "token", os.environ[TOKEN_VARIABLE])
        if self.token is not None and not self.token.strip():
            raise ValueError("--token must not be empty")
        if not is_loopback(self.host) and not self.token and not self.insecure_bind:
            raise ValueError(f"--host {self.host} is reachable from other machines: give a --token (or "
                             f"${TOKEN_VARIABLE}), or --insecure-bind to serve it without one")  # fmt: skip

    def limits(self) -> dict:
        return {"max_batch": self.max_batch, "max_wait_ms": self.max_wait_ms,
                "max_request_bytes": self.max_request_bytes, "max_frames": self.max_frames,
                "max_sessions": self.max_sessions, "max_envs": self.max_envs,
                "session_idle_s": self.session_idle_s}  # fmt: skip
