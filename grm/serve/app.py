"""The reward-model service: stateless progress of episodes, online-RL sessions, health, model info, metrics."""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging

import numpy as np
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, PlainTextResponse
from pydantic import BaseModel, Field

from grm import __version__
from grm.fusion import PAPER_LIBERO_ALPHA
from grm.models.hop_model import HopModel
from grm.reward.online import RewardConfig, RewardStep
from grm.serve.batcher import Batcher, ModelError
from grm.serve.codec import BadInput, check_views, decode_pictures, fitted
from grm.serve.config import ServeConfig
from grm.serve.limits import Guard
from grm.serve.metrics import Metrics
from grm.serve.progress import (
    EpisodeIn,
    ProgressIn,
    count_frames,
    decode_episode,
    episode_frames,
    episode_progress,
    multipart_arrays,
)
from grm.serve.sessions import Sessions
from grm.shaping import DEFAULT_DELTA

log = logging.getLogger("grm.serve")
Encoded = dict[str, str]  # view -> base64 picture


class SessionIn(BaseModel):
    views: list[str] | None = None  # checked at every reset and step when given
    gamma: float = Field(0.99, ge=0, le=1)
    delta: float = Field(DEFAULT_DELTA, ge=0, le=1)
    alpha: float = Field(PAPER_LIBERO_ALPHA, ge=0)
    eps: float = Field(1e-3, gt=0)
    consistency: bool = True
    naive: bool = False


class ResetIn(BaseModel):
    observations: list[Encoded] = Field(min_length=1)  # s_init of each environment reset
    tasks: str | list[str]
    goal: Encoded | list[Encoded | None] | None = None
    envs: list[int] | None = None  # None: (re)start every environment


class StepIn(BaseModel):
    observations: list[Encoded] = Field(min_length=1)
    envs: list[int] | None = None


class RobometerSample(BaseModel):
    task: str = Field(min_length=1)
    frames: list[str] | None = None  # base64 pictures of one camera, in time order
    frames_b64: list[str] | None = None  # Robometer's name for the same


class RobometerIn(BaseModel):
    samples: list[RobometerSample] = Field(min_length=1)


def model_info(model: HopModel, config: ServeConfig) -> dict:
    model_config = getattr(model, "config", None)
    return {"kind": model.kind, "views": list(getattr(model_config, "views", ()) or []),
            "max_views": max_views(model), "image_size": model.image_size,
            "prompt_format": getattr(model_config, "prompt_format", None), "grm_version": __version__,
            "limits": config.limits()}  # fmt: skip


def max_views(model: HopModel) -> int:
    return int(getattr(getattr(model, "config", None), "max_views", 4))


def step_json(step: RewardStep) -> dict:
    def floats(values):
        return [None if np.isnan(v) else float(v) for v in np.asarray(values, dtype=float)]

    return {"envs": step.envs.tolist(), "progress": floats(step.progress), "reward": floats(step.reward),
            "previous_progress": floats(step.previous_progress), "gold": floats(step.gold),
            "weight": floats(step.weight), "hops": [floats(row) for row in step.hops]}  # fmt: skip


def create_app(model: HopModel, config: ServeConfig) -> Guard:
    """The ASGI app: FastAPI behind the Guard (token, limits, metrics, access log)."""
    metrics = Metrics()
    return Guard(endpoints(model, config, metrics), metrics, config.token, config.max_request_bytes,
                 config.body_timeout_s)  # fmt: skip


def endpoints(model: HopModel, config: ServeConfig, metrics: Metrics) -> FastAPI:
    batcher = Batcher(model.predict, config.max_batch, config.max_wait_ms, metrics)
    sessions = Sessions(model, batcher, config.max_sessions, config.max_envs, config.session_idle_s)
    size, views_max = model.image_size, max_views(model)

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        batcher.start()

        async def sweep():
            while True:
                await asyncio.sleep(min(config.session_idle_s / 4, 30))
                sessions.expire()

        sweeper = asyncio.get_running_loop().create_task(sweep())
        yield
        sweeper.cancel()
        await batcher.stop()  # SIGTERM: uvicorn has let in-flight requests finish; queued batches finish here

    app = FastAPI(title="grm serve", docs_url=None, redoc_url=None, openapi_url=None, lifespan=lifespan)
    app.state.batcher, app.state.sessions = batcher, sessions

    @app.exception_handler(BadInput)
    async def bad_input(request: Request, exc: BadInput) -> JSONResponse:
        return JSONResponse({"error": exc.message, "field": exc.field}, status_code=exc.status)

    @app.exception_handler(RequestValidationError)
    async def malformed(request: Request, exc: RequestValidationError) -> JSONResponse:
        errors = exc.errors()
        fields = [".".join(map(str, e["loc"][1:])) or "body" for e in errors]
        why = "; ".join(f"{f}: {e['msg']}" for f, e in zip(fields, errors, strict=True))
        return JSONResponse({"error": why, "field": fields[0] if fields else "body"}, status_code=422)

    @app.exception_handler(ModelError)
    async def model_failed(request: Request, exc: ModelError) -> JSONResponse:
        return JSONResponse({"error": str(exc), "field": "model"}, status_code=503)

    @app.get("/health")
    async def health() -> dict:
        return {"status": "ok", "sessions": len(sessions), "queue_hops": metrics.queue_depth}

    @app.get("/model_info")
    async def info() -> dict:
        return model_info(model, config)

    @app.get("/metrics")
    async def metrics_text() -> PlainTextResponse:
        metrics.sessions = len(sessions)
        return PlainTextResponse(metrics.render())

    async def progress_of(episodes: list, alpha: float = PAPER_LIBERO_ALPHA) -> list[dict]:
        count_frames(episodes, config.max_frames)
        return await episode_progress(batcher, episodes, alpha)

    def frame_budget(frames: int) -> None:
        if frames > config.max_frames:
            raise BadInput("episodes", f"{frames} frames in one request, the limit is {config.max_frames}")

    @app.post("/progress")
    async def progress(body: ProgressIn) -> dict:
        frame_budget(sum(len(f) for ep in body.episodes for f in ep.frames.values()))
        episodes = [decode_episode(ep, f"episodes[{i}]", size, views_max) for i, ep in enumerate(body.episodes)]
        return {"episodes": await progress_of(episodes, body.alpha)}

    def robometer(results: list[dict]) -> dict:
        fused = [r["progress"]["fused+consistency"] for r in results]
        return {"outputs_progress": {"progress_pred": fused}, "episodes": results}

    @app.post("/evaluate_batch")
    async def evaluate_batch(body: RobometerIn) -> dict:
        episodes = []
        for i, s in enumerate(body.samples):
            frames = s.frames if s.frames is not None else s.frames_b64
            if not frames:
                raise BadInput(f"samples[{i}].frames", "give the episode's frames (base64 pictures)")
            frame_budget(len(frames))
            episodes.append(EpisodeIn(task=s.task, frames={"front": frames}))
        decoded = [decode_episode(ep, f"samples[{i}]", size, views_max) for i, ep in enumerate(episodes)]
        return robometer(await progress_of(decoded))

    @app.post("/evaluate_batch_npy")
    async def evaluate_batch_npy(request: Request) -> dict:
        texts, arrays = multipart_arrays(request.headers.get("content-type", ""), await request.body())
        try:
            samples = json.loads(texts.get("samples", ""))
            assert isinstance(samples, list) and samples and all(isinstance(s, dict) for s in samples)
        except (ValueError, AssertionError):
            raise BadInput(
                "samples", 'a JSON list of {"task": ...}, one per .npy part sample_0, sample_1, ...'
            ) from None
        episodes = []
        for i, s in enumerate(samples):
            stack, field = arrays.get(f"sample_{i}"), f"sample_{i}"
            if stack is None or stack.ndim != 4 or stack.shape[-1] != 3:
                raise BadInput(field, f"a (T, H, W, 3) uint8 .npy part, got {None if stack is None else stack.shape}")
            if not isinstance(s.get("task"), str) or not s["task"]:
                raise BadInput(f"samples[{i}].task", "the task text")
            frame_budget(len(stack))
            view = s.get("view", "front")
            check_views([view], views_max, f"samples[{i}].view")
            fitted_stack = np.stack([fitted({view: f}, None, size, field)[view] for f in stack])
            episodes.append(episode_frames(s["task"], {view: fitted_stack}, None, None, False, field))
        return robometer(await progress_of(episodes))

    @app.post("/sessions")
    async def create_session(body: SessionIn) -> dict:
        if body.views is not None:
            check_views(body.views, views_max, "views")
        reward = RewardConfig(gamma=body.gamma, delta=body.delta, alpha=body.alpha, eps=body.eps,
                              consistency=body.consistency, naive=body.naive)  # fmt: skip
        return {"id": sessions.create(reward, body.views)}

    def observations(encoded: list[Encoded], views: list[str] | None, field: str) -> list:
        frame_budget(len(encoded))
        return [decode_pictures(o, views, size, views_max, f"{field}[{i}]") for i, o in enumerate(encoded)]

    @app.post("/sessions/{key}/reset")
    async def reset(key: str, body: ResetIn) -> dict:
        views = sessions.get(key).views
        observed = observations(body.observations, views, "observations")
        goal = body.goal
        if isinstance(goal, dict):
            goal = decode_pictures(goal, views, size, views_max, "goal")
        elif isinstance(goal, list):
            goal = [None if g is None else decode_pictures(g, views, size, views_max, f"goal[{i}]")
                    for i, g in enumerate(goal)]  # fmt: skip
        progress = await sessions.reset(key, observed, body.tasks, goal, body.envs)
        return {"progress": progress.tolist()}

    @app.post("/sessions/{key}/step")
    async def step(key: str, body: StepIn) -> dict:
        views = sessions.get(key).views
        observed = observations(body.observations, views, "observations")
        return step_json(await sessions.step(key, observed, body.envs))

    @app.delete("/sessions/{key}")
    async def delete(key: str) -> dict:
        sessions.delete(key)
        return {"deleted": key}

    return app
