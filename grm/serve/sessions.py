"""Per-session online reward state (a GRMReward each), its hops predicted by the shared batcher.

A session is used by one step at a time (its lock), expires after `idle_s`
without a request, and the store holds at most `max_sessions`, so memory stays
bounded by max_sessions x max_envs x (init, goal, last) pictures.
"""

from __future__ import annotations

import asyncio
import secrets
import time
from dataclasses import dataclass, field

from grm.models.hop_model import HopModel
from grm.reward.online import GRMReward, RewardConfig, RewardStep
from grm.serve.batcher import Batcher
from grm.serve.codec import BadInput


@dataclass
class Session:
    reward: GRMReward
    views: list[str] | None
    lock: asyncio.Lock = field(default_factory=asyncio.Lock)
    used: float = field(default_factory=time.monotonic)


class Sessions:
    def __init__(self, model: HopModel, batcher: Batcher, max_sessions: int, max_envs: int, idle_s: float):
        self.model, self.batcher = model, batcher
        self.max_sessions, self.max_envs, self.idle_s = max_sessions, max_envs, idle_s
        self._open: dict[str, Session] = {}

    def __len__(self) -> int:
        return len(self._open)

    def expire(self) -> int:
        now = time.monotonic()
        old = [k for k, s in self._open.items() if now - s.used > self.idle_s and not s.lock.locked()]
        for key in old:
            del self._open[key]
        return len(old)

    def create(self, config: RewardConfig, views: list[str] | None) -> str:
        self.expire()
        if len(self._open) >= self.max_sessions:
            raise BadInput("sessions", f"all {self.max_sessions} sessions are open: DELETE finished ones (idle ones "
                                       f"expire after {self.idle_s:g} s)", status=429)  # fmt: skip
        key = secrets.token_urlsafe(12)
        self._open[key] = Session(GRMReward(self.model, config), views)
        return key

    def get(self, key: str) -> Session:
        session = self._open.get(key)
        if session is None:
            raise BadInput("session", f"no session {key!r} (it expired after {self.idle_s:g} s idle, or was "
                                      "deleted): POST /sessions for a new one", status=404)  # fmt: skip
        session.used = time.monotonic()
        return session

    def delete(self, key: str) -> None:
        self.get(key)
        del self._open[key]

    async def step(self, key: str, observations: list, envs: list[int] | None) -> RewardStep:
        session = self.get(key)
        async with session.lock:
            try:
                planned = session.reward.plan_step(observations, envs)
            except RuntimeError as exc:
                raise BadInput("session", f"{exc}: POST /sessions/{key}/reset first", status=409) from None
            except ValueError as exc:
                raise BadInput("observations", str(exc)) from None
            predicted = await self.batcher.submit(planned.samples)
            session.used = time.monotonic()
            return session.reward.finish_step(planned, predicted)

    async def reset(self, key: str, observations: list, tasks, goal, envs: list[int] | None):
        session = self.get(key)
        if envs is None and len(observations) > self.max_envs:
            raise BadInput("observations", f"{len(observations)} environments; a session holds at most "
                                           f"{self.max_envs}")  # fmt: skip
        async with session.lock:
            try:
                return session.reward.reset(observations, tasks, goal, envs)
            except ValueError as exc:
                raise BadInput("observations", str(exc)) from None
