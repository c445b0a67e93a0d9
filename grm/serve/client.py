"""Clients of `grm serve`: `Client` (sync), `AsyncClient` (asyncio) and `RemoteGRMReward`, a GRMReward whose
model runs in the server, so the gymnasium wrappers work unchanged against it.

Every call has a timeout; a request that never reached the server (connection
refused or reset before it was sent) is retried, and so is a 503 (the model
failed) on calls that change no state. Any other error answer raises ServeError
with the server's message and the field it names.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Sequence
from dataclasses import asdict
from typing import Any

import httpx
import numpy as np

from grm.models.samples import Pictures
from grm.reward.online import GRMReward, RewardConfig, RewardStep, fit_pictures
from grm.serve.codec import encode_picture

DEFAULT = RewardConfig()
RETRIED = (httpx.ConnectError, httpx.ConnectTimeout, httpx.RemoteProtocolError)


class ServeError(RuntimeError):
    def __init__(self, status: int, error: str, field: str | None):
        super().__init__(f"{status} {field or ''}: {error}")
        self.status, self.error, self.field = status, error, field


def encoded(pictures: Pictures, fmt: str = "npy") -> dict[str, str]:
    return {view: encode_picture(p, fmt) for view, p in pictures.items()}


def _answer(response: httpx.Response) -> Any:
    if response.status_code < 400:
        return response.json() if response.headers.get("content-type", "").startswith("application/json") else \
            response.text  # fmt: skip
    try:
        body = response.json()
    except ValueError:
        body = {"error": response.text}
    raise ServeError(response.status_code, body.get("error", str(body)), body.get("field"))


def _retry(response: httpx.Response | None, idempotent: bool) -> bool:
    return response is not None and response.status_code == 503 and idempotent


class _Api:
    """The calls, written once: `_send` returns the answer (Client) or an awaitable of it (AsyncClient)."""

    def __init__(self, url: str, token: str | None = None, timeout: float = 30.0, retries: int = 2):
        self.url, self.retries = url.rstrip("/"), retries
        self.headers = {"authorization": f"Bearer {token}"} if token else {}
        self.timeout = httpx.Timeout(timeout)

    def _send(self, method: str, path: str, body: Any = None, idempotent: bool = False):
        raise NotImplementedError

    def health(self):
        return self._send("GET", "/health", idempotent=True)

    def model_info(self):
        return self._send("GET", "/model_info", idempotent=True)

    def progress(self, episodes: list[dict], alpha: float | None = None):
        """Per-frame progress of episodes ({"task", "frames": {view: [base64]}, "goal"?, "start"?, "no_goal"?})."""
        body = {"episodes": episodes, **({"alpha": alpha} if alpha is not None else {})}
        return self._send("POST", "/progress", body, idempotent=True)

    def create_session(self, config: RewardConfig = DEFAULT, views: Sequence[str] | None = None):
        options = {k: v for k, v in asdict(config).items() if k != "batch_size"}
        return self._send("POST", "/sessions", {**options, "views": list(views) if views else None})

    def reset(self, session: str, observations: list[dict], tasks, goal=None, envs=None):
        body = {"observations": observations, "tasks": tasks, "goal": goal, "envs": _ints(envs)}
        return self._send("POST", f"/sessions/{session}/reset", body)

    def step(self, session: str, observations: list[dict], envs=None):
        return self._send("POST", f"/sessions/{session}/step", {"observations": observations, "envs": _ints(envs)})

    def delete_session(self, session: str):
        return self._send("DELETE", f"/sessions/{session}")


def _ints(envs) -> list[int] | None:
    return None if envs is None else [int(i) for i in envs]


class Client(_Api):
    def __init__(self, url: str, token: str | None = None, timeout: float = 30.0, retries: int = 2):
        super().__init__(url, token, timeout, retries)
        self.http = httpx.Client(base_url=self.url, headers=self.headers, timeout=self.timeout)

    def _send(self, method: str, path: str, body: Any = None, idempotent: bool = False):
        for attempt in range(self.retries + 1):
            response = None
            try:
                response = self.http.request(method, path, json=body)
            except RETRIED:
                if attempt == self.retries:
                    raise
            if response is not None and (attempt == self.retries or not _retry(response, idempotent)):
                return _answer(response)
            time.sleep(0.05 * 2**attempt)

    def close(self) -> None:
        self.http.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class AsyncClient(_Api):
    def __init__(self, url: str, token: str | None = None, timeout: float = 30.0, retries: int = 2):
        super().__init__(url, token, timeout, retries)
        self.http = httpx.AsyncClient(base_url=self.url, headers=self.headers, timeout=self.timeout)

    async def _send(self, method: str, path: str, body: Any = None, idempotent: bool = False):
        for attempt in range(self.retries + 1):
            response = None
            try:
                response = await self.http.request(method, path, json=body)
            except RETRIED:
                if attempt == self.retries:
                    raise
            if response is not None and (attempt == self.retries or not _retry(response, idempotent)):
                return _answer(response)
            await asyncio.sleep(0.05 * 2**attempt)

    async def aclose(self) -> None:
        await self.http.aclose()

    async def __aenter__(self) -> AsyncClient:
        return self

    async def __aexit__(self, *exc) -> None:
        await self.aclose()


class RemoteGRMReward:
    """GRMReward's reset/step/progress against a server session: a drop-in for the gymnasium wrappers."""

    def __init__(self, url: str | Client, config: RewardConfig = DEFAULT, views: Sequence[str] | None = None,
                 token: str | None = None, timeout: float = 30.0):  # fmt: skip
        self.client = url if isinstance(url, Client) else Client(url, token, timeout)
        self.config, self.views = config, list(views) if views else None
        self.image_size = self.client.model_info()["image_size"]
        self.session = self.client.create_session(config, self.views)["id"]
        self.progress = np.zeros(0)

    @property
    def num_envs(self) -> int:
        return len(self.progress)

    def _wire(self, pictures: Pictures | None) -> dict | None:
        # fitted here as the server would, so only model-sized pictures cross the network
        return None if pictures is None else encoded(fit_pictures(pictures, (), self.image_size, "observation"))

    def reset(self, observations: Sequence[Pictures], tasks: str | Sequence[str], goal=None,
              envs: Sequence[int] | None = None) -> np.ndarray:  # fmt: skip
        goal = self._wire(goal) if isinstance(goal, dict) or goal is None else [self._wire(g) for g in goal]
        tasks = tasks if isinstance(tasks, str) else list(tasks)
        answer = self.client.reset(self.session, [self._wire(o) for o in observations], tasks, goal, envs)
        progress = np.asarray(answer["progress"], dtype=float)
        if envs is None:
            self.progress = progress.copy()
        else:
            self.progress[np.asarray(envs, dtype=int)] = progress
        return progress

    def step(self, observations: Sequence[Pictures], envs: Sequence[int] | None = None) -> RewardStep:
        answer = self.client.step(self.session, [self._wire(o) for o in observations], envs)

        def array(key: str) -> np.ndarray:
            return np.array([np.nan if v is None else v for v in answer[key]], dtype=float)

        hops = np.array([[np.nan if v is None else v for v in row] for row in answer["hops"]], dtype=float)
        step = RewardStep(np.asarray(answer["envs"], dtype=int), array("reward"), array("progress"),
                          array("previous_progress"), array("gold"), array("weight"), hops.reshape(-1, 3))  # fmt: skip
        self.progress[step.envs] = step.progress
        return step

    def close(self) -> None:
        self.client.delete_session(self.session)


def remote(url: str, config: RewardConfig = DEFAULT, **kwargs) -> RemoteGRMReward:
    """`GRMReward.remote(url)`: the online reward of a `grm serve` server."""
    return RemoteGRMReward(url, config, **kwargs)


__all__ = ["AsyncClient", "Client", "GRMReward", "RemoteGRMReward", "ServeError", "encoded", "remote"]
