"""The options of `grm annotate serve` (light: no web framework import)."""

from __future__ import annotations

from dataclasses import dataclass

from grm.cli_options import option
from grm.loopback import is_loopback

__all__ = ["ServeConfig", "is_loopback"]


@dataclass(frozen=True)
class ServeConfig:
    host: str = option("127.0.0.1", help="Address to listen on; any other than loopback needs --token.")
    port: int = option(8080, min=0, max=65535, help="Port to listen on (0: any free one).")
    token: str | None = option(
        None, help="Require this token: an `Authorization: Bearer` header, or open the printed ?token= link once."
    )
    size: int = option(192, min=32, help="Longer side of the images in the review recordings, pixels.")
    max_frames: int = option(600, min=2, help="Log at most this many frames per view (longer episodes are strided).")

    def __post_init__(self) -> None:
        if not is_loopback(self.host) and not self.token:
            raise ValueError(f"--host {self.host} is reachable from other machines: give a --token as well")
        if self.token is not None and not self.token.strip():
            raise ValueError("--token must not be empty")
