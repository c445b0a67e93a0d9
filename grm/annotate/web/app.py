"""The review web app: the episode list, one page per episode, and the JSON API its keys call."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import closing, contextmanager
from pathlib import Path
from typing import Any

from fastapi import FastAPI, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from fastapi.templating import Jinja2Templates
from pydantic import BaseModel

from grm.annotate.web.assets import VIEWER_FILES, viewer_assets
from grm.annotate.web.auth import token_middleware
from grm.annotate.web.config import ServeConfig
from grm.annotate.web.decide import Action, decide
from grm.annotate.web.recordings import Recordings
from grm.annotate.web.state import Filters, episode_list, episode_state
from grm.annotate.workflow import describe, review_queue, usable_episodes
from grm.annotations import AnnotationError, AnnotationStore
from grm.corpus import Corpus

HERE = Path(__file__).parent
SHORTCUTS = (
    ("k", "keyframe at the current frame"),
    ("[ / ]", "move the nearest keyframe one frame earlier / later"),
    ("x", "delete the nearest keyframe"),
    ("r", "rename the segment at the current frame"),
    ("a", "accept the episode's keyframes"),
    ("j", "reject the episode (asks for a reason)"),
    ("n", "next episode to review"),
)


class DecisionIn(BaseModel):
    action: str
    author: str
    base: int | None = None
    frame: int | None = None
    delta: int = 1
    name: str = ""
    note: str = ""


def create_app(corpus_root: Path, config: ServeConfig, viewer_folder: Path | None = None) -> FastAPI:
    corpus = Corpus(corpus_root)
    if not corpus.root.is_dir():
        raise FileNotFoundError(f"no corpus at {corpus.root}")
    recordings = Recordings(corpus, config.size, config.max_frames)
    templates = Jinja2Templates(directory=HERE / "templates")
    app = FastAPI(title="grm annotate", docs_url=None, redoc_url=None, openapi_url=None)
    app.mount("/static", StaticFiles(directory=HERE / "static"), name="static")
    if config.token:
        app.middleware("http")(token_middleware(config.token))

    @contextmanager
    def store() -> Iterator[AnnotationStore]:
        with closing(AnnotationStore.of_corpus(corpus.root)) as opened:  # one connection per request and thread
            yield opened

    def episode(episode_id: str) -> dict[str, Any]:
        found = usable_episodes(corpus).get(episode_id)
        if found is None:
            raise HTTPException(404, f"no usable episode {episode_id!r} in this corpus")
        return found

    def state(row: dict[str, Any], opened: AnnotationStore) -> dict[str, Any]:
        return episode_state(row, opened, [eid for eid, _ in review_queue(corpus, opened)])

    @app.exception_handler(AnnotationError)
    async def refused(request: Request, exc: AnnotationError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=400)

    @app.exception_handler(RequestValidationError)
    async def malformed(request: Request, exc: RequestValidationError) -> JSONResponse:
        why = "; ".join(f"{'.'.join(map(str, e['loc'][1:])) or 'body'}: {e['msg']}" for e in exc.errors())
        return JSONResponse({"detail": f"malformed request: {why}"}, status_code=422)

    @app.exception_handler(HTTPException)
    async def http_error(request: Request, exc: HTTPException) -> HTMLResponse | JSONResponse:
        if request.url.path.startswith(("/api/", "/recordings/", "/viewer/")):
            return JSONResponse({"detail": exc.detail}, status_code=exc.status_code)
        return templates.TemplateResponse(request, "error.html", {"status": exc.status_code, "detail": exc.detail},
                                          status_code=exc.status_code)  # fmt: skip

    @app.get("/", response_class=HTMLResponse)
    def index(request: Request, source: str = "", task: str = "", status: str = "", author: str = ""):
        filters = Filters(source, task, status, author)
        with store() as opened:
            listing = episode_list(usable_episodes(corpus), opened, filters)
        return templates.TemplateResponse(request, "index.html", {**listing, "filters": filters, "corpus": corpus.root})

    @app.get("/episodes/{episode_id}", response_class=HTMLResponse)
    def episode_page(request: Request, episode_id: str):
        row = episode(episode_id)
        with store() as opened:
            initial = state(row, opened)
        return templates.TemplateResponse(request, "episode.html", {"state": initial, "shortcuts": SHORTCUTS})

    @app.get("/api/episodes/{episode_id}")
    def episode_json(episode_id: str) -> dict[str, Any]:
        row = episode(episode_id)
        with store() as opened:
            return state(row, opened)

    @app.post("/api/episodes/{episode_id}")
    def record(episode_id: str, body: DecisionIn) -> dict[str, Any]:
        row = episode(episode_id)
        with store() as opened:
            decision, conflict = decide(row, opened, Action(**body.model_dump()))
            return {"decision": describe(decision), "conflict": conflict, "state": state(row, opened)}

    @app.get("/api/signals/{episode_id}")
    def signals(episode_id: str) -> dict[str, Any]:
        row = episode(episode_id)
        with store() as opened:
            history = opened.history(episode_id)
        return {"signals": recordings.prepare(row, history)[1]}

    @app.get("/recordings/{episode_id}.rrd")
    def recording(episode_id: str) -> FileResponse:
        row = episode(episode_id)
        with store() as opened:
            history = opened.history(episode_id)
        return FileResponse(recordings.prepare(row, history)[0], media_type="application/octet-stream")

    @app.get("/viewer/{name}")
    def viewer(name: str) -> FileResponse:
        if name not in VIEWER_FILES:
            raise HTTPException(404, f"no viewer file {name!r}")
        media = "application/wasm" if name.endswith(".wasm") else "text/javascript"
        return FileResponse(viewer_assets(viewer_folder) / name, media_type=media,
                            headers={"Cache-Control": "max-age=86400"})  # fmt: skip

    return app
