"""Bad input, limits, auth and model failures: 4xx (or 503) JSON naming the field; the server keeps serving."""

import base64
import io

import httpx
import numpy as np
import pytest

from grm.serve.app import create_app
from grm.serve.client import Client, ServeError, encoded
from grm.serve.config import TOKEN_VARIABLE, ServeConfig
from tests.serve.conftest import SIZE, VIEWS, pictures

RNG = np.random.default_rng(0)
GOOD = encoded(pictures(RNG))


def post(server, path, **kwargs):
    return httpx.post(f"{server.url}{path}", timeout=10, **kwargs)


def episode(frames=None, **extra):
    return {"episodes": [{"task": "t", "frames": frames or {v: [GOOD[v]] * 2 for v in VIEWS}, **extra}]}


def npy(array) -> str:
    buffer = io.BytesIO()
    np.save(buffer, array)
    return base64.b64encode(buffer.getvalue()).decode()


@pytest.mark.parametrize(("body", "status", "field"), [
    (episode({"front": ["%%%"]}), 400, "episodes[0].frames.front[0]"),  # not base64
    (episode({"front": [base64.b64encode(b"not a picture").decode()]}), 400, "episodes[0].frames.front[0]"),
    (episode({"front": [npy(np.zeros((4, 4), np.uint8))]}), 400, "episodes[0].frames.front[0]"),  # wrong shape
    (episode({"front": [npy(np.zeros((4, 4, 3), np.float32))]}), 400, "episodes[0].frames.front[0]"),  # dtype
    (episode({"sky": [GOOD["front"]]}), 400, "episodes[0].frames"),  # unknown view
    (episode({v: [GOOD["front"]] for v in ("front", "top", "back", "wrist", "side_left")}), 400, "episodes[0].frames"),
    (episode({"front": [GOOD["front"]] * 2, "wrist": [GOOD["wrist"]]}), 400, "episodes[0].frames"),  # ragged
    (episode({"front": [GOOD["front"]] * 65}), 400, "episodes"),  # max frames
    (episode(goal={"top": GOOD["front"]}), 400, "episodes[0].goal"),  # goal views differ
    ({"episodes": []}, 422, "episodes"),
    ({"nothing": 1}, 422, "episodes"),
])  # fmt: skip
def test_bad_progress_requests_are_named(server, body, status, field):
    answer = post(server, "/progress", json=body)
    assert answer.status_code == status, answer.text
    assert answer.json()["field"] == field and answer.json()["error"]


def test_oversized_and_malformed_bodies(server):
    assert post(server, "/progress", content=b"x" * (3 << 20)).status_code == 413

    def chunks():  # no content-length: the limit still holds while reading
        for _ in range(40):
            yield b"x" * (100 << 10)

    assert post(server, "/progress", content=chunks()).status_code == 413
    assert post(server, "/progress", content=b"{not json").status_code == 422
    assert post(server, "/evaluate_batch_npy", content=b"x").json()["field"] == "content-type"


def test_sessions_bad_input_and_limits(server):
    with Client(server.url, retries=0) as client:
        with pytest.raises(ServeError) as unknown:
            client.step("nope", [GOOD])
        assert unknown.value.status == 404 and unknown.value.field == "session"
        session = client.create_session(views=VIEWS)["id"]
        with pytest.raises(ServeError) as early:
            client.step(session, [GOOD])
        assert early.value.status == 409
        with pytest.raises(ServeError) as wrong_views:
            client.reset(session, [{"front": GOOD["front"]}], "t")
        assert wrong_views.value.status == 400 and "views" in wrong_views.value.error
        with pytest.raises(ServeError) as too_many_envs:
            client.reset(session, [GOOD] * 9, "t")
        assert too_many_envs.value.status == 400
        client.reset(session, [GOOD, GOOD], "t", GOOD)
        with pytest.raises(ServeError) as bad_env:
            client.step(session, [GOOD], envs=[5])
        assert bad_env.value.status == 400 and "envs" in bad_env.value.error
        with pytest.raises(ServeError) as bad_option:
            client._send("POST", "/sessions", {"gamma": 2})
        assert bad_option.value.status == 422 and bad_option.value.field == "gamma"
        assert len(client.step(session, [GOOD, GOOD])["progress"]) == 2
        client.delete_session(session)


def test_max_sessions_and_idle_expiry(server):
    sessions = server.app.state.sessions
    with Client(server.url, retries=0) as client:
        opened = [client.create_session()["id"] for _ in range(sessions.max_sessions - len(sessions))]
        with pytest.raises(ServeError) as full:
            client.create_session()
        assert full.value.status == 429
        idle, sessions.idle_s = sessions.idle_s, 0.0
        try:
            client.create_session()  # the idle ones expired to make room
        finally:
            sessions.idle_s = idle
        assert len(sessions) == 1 and opened


def test_a_model_error_is_a_503_and_others_still_get_answers(server):
    batcher = server.app.state.batcher
    original = batcher.predict

    def breaks_on_boom(samples):
        if any(s.task == "boom" for s in samples):
            raise RuntimeError("CUDA out of memory (simulated)")
        return original(samples)

    batcher.predict = breaks_on_boom
    try:
        bad = post(server, "/progress", json={"episodes": [{"task": "boom", "frames": {"front": [GOOD["front"]]}}]})
        assert bad.status_code == 503 and "out of memory" in bad.json()["error"]
        assert post(server, "/progress", json=episode()).status_code == 200
    finally:
        batcher.predict = original


def test_token_and_binding_rules(model, monkeypatch):
    with pytest.raises(ValueError, match="--token"):
        ServeConfig(host="0.0.0.0")
    assert ServeConfig(host="0.0.0.0", insecure_bind=True).token is None
    monkeypatch.setenv(TOKEN_VARIABLE, "s3cret")
    config = ServeConfig(host="0.0.0.0")
    assert config.token == "s3cret"
    transport = httpx.ASGITransport(app=create_app(model, config))

    async def calls():
        async with httpx.AsyncClient(transport=transport, base_url="http://grm") as client:
            refused = await client.get("/model_info")
            allowed = await client.get("/model_info", headers={"authorization": "Bearer s3cret"})
            return refused, allowed, await client.get("/health")

    import asyncio

    refused, allowed, health = asyncio.run(calls())
    assert refused.status_code == 401 and refused.json()["field"] == "authorization"
    assert allowed.status_code == 200 and allowed.json()["image_size"] == SIZE
    assert health.status_code == 200
