"""`grm serve` against a real loopback server: answers equal in-process ones, batching, sessions, clients."""

import asyncio
import io

import httpx
import numpy as np
import pytest

from grm.eval.perspectives import EpisodeFrames, predict_hops, progress_curves
from grm.reward.online import GRMReward, GRMRewardVectorWrapper, RewardConfig
from grm.serve.client import AsyncClient, Client, RemoteGRMReward, encoded
from tests.serve.conftest import SIZE, VIEWS, pictures


def episode(rng, frames=5):
    stacks = {v: rng.integers(0, 255, (frames, SIZE, SIZE, 3), dtype=np.uint8) for v in VIEWS}
    frames = {v: [encoded({v: f})[v] for f in s] for v, s in stacks.items()}
    return stacks, {"task": "open the drawer", "frames": frames}


def in_process_curves(model, stacks, task="open the drawer"):
    ep = EpisodeFrames({"episode_id": "x", "task": task, "views": VIEWS}, list(range(len(stacks[VIEWS[0]]))), stacks,
                       {v: stacks[v][0] for v in VIEWS}, {v: stacks[v][-1] for v in VIEWS})  # fmt: skip
    [hops] = predict_hops(model, [ep])
    return progress_curves(ep.frames, hops)


def test_health_and_model_info(server):
    with Client(server.url) as client:
        assert client.health()["status"] == "ok"
        info = client.model_info()
    assert info["kind"] == "compact" and info["image_size"] == SIZE and info["limits"]["max_batch"] == 64
    assert "grm_version" in info and info["max_views"] == 4


def test_progress_equals_the_in_process_curves(server, model):
    rng = np.random.default_rng(0)
    (s1, e1), (s2, e2) = episode(rng), episode(rng, 3)
    with Client(server.url) as client:
        answer = client.progress([e1, e2])["episodes"]
    for stacks, got in ((s1, answer[0]), (s2, answer[1])):
        want = in_process_curves(model, stacks)
        for name, curve in want.progress.items():
            np.testing.assert_allclose(np.array(got["progress"][name], dtype=float), curve, atol=1e-6)
        np.testing.assert_allclose(got["weights"], want.weights, atol=1e-6)
        assert got["judgment"] in ("SE", "PSE", "FE", "undetermined")


def test_robometer_clients_work_unchanged(server, model):
    rng = np.random.default_rng(1)
    frames = rng.integers(0, 255, (4, SIZE, SIZE, 3), dtype=np.uint8)
    want = in_process_curves_one(model, frames)
    as_jpeg = [encoded({"front": f}, "png")["front"] for f in frames]  # PNG: lossless, so answers compare
    json_answer = httpx.post(f"{server.url}/evaluate_batch", json={"samples": [{"task": "t", "frames_b64": as_jpeg}]})
    assert json_answer.status_code == 200, json_answer.text
    np.testing.assert_allclose(json_answer.json()["outputs_progress"]["progress_pred"][0], want, atol=1e-6)
    buffer = io.BytesIO()
    np.save(buffer, frames)
    npy = httpx.post(f"{server.url}/evaluate_batch_npy", data={"samples": '[{"task": "t"}]'},
                     files={"sample_0": ("sample_0.npy", buffer.getvalue(), "application/octet-stream")})  # fmt: skip
    assert npy.status_code == 200, npy.text
    np.testing.assert_allclose(npy.json()["outputs_progress"]["progress_pred"][0], want, atol=1e-6)


def in_process_curves_one(model, frames):
    stacks = {"front": frames}
    ep = EpisodeFrames({"episode_id": "x", "task": "t", "views": ["front"]}, list(range(len(frames))), stacks,
                       {"front": frames[0]}, {"front": frames[-1]})  # fmt: skip
    [hops] = predict_hops(model, [ep])
    return progress_curves(ep.frames, hops).progress["fused+consistency"]


def stream(seed, steps=4, envs=1):
    rng = np.random.default_rng(seed)
    return [[pictures(rng) for _ in range(envs)] for _ in range(steps + 2)]  # goal, start, steps


def test_concurrent_sessions_are_batched_and_equal_unbatched_answers(server, model):
    clients, steps = 12, 4
    streams = [stream(seed, steps, envs=2) for seed in range(clients)]

    async def one(client: AsyncClient, frames):
        session = (await client.create_session(views=VIEWS))["id"]
        await client.reset(session, [encoded(p) for p in frames[1]], "open the drawer", [encoded(p) for p in frames[0]])
        out = [await client.step(session, [encoded(p) for p in now]) for now in frames[2:]]
        await client.delete_session(session)
        return out

    async def everyone():
        async with AsyncClient(server.url) as client:
            return await asyncio.gather(*(one(client, s) for s in streams))

    batches_before = server.app.state.batcher.metrics.batch_size.count
    answers = asyncio.run(everyone())
    metrics = server.app.state.batcher.metrics.batch_size
    calls = metrics.count - batches_before
    assert calls < clients * steps / 2, f"{calls} model calls for {clients * steps} steps: not batched"
    for frames, got in zip(streams, answers, strict=True):
        local = GRMReward(model, RewardConfig())
        local.reset(frames[1], "open the drawer", frames[0])
        for now, answer in zip(frames[2:], got, strict=True):
            want = local.step(now)
            np.testing.assert_allclose(answer["progress"], want.progress, atol=1e-6)
            np.testing.assert_allclose(answer["reward"], want.reward, atol=1e-6)
            np.testing.assert_allclose(answer["weight"], want.weight, atol=1e-6)


def test_remote_reward_is_a_drop_in_for_grm_reward(server, model):
    frames = stream(7, steps=3, envs=3)
    remote, local = RemoteGRMReward(server.url, views=VIEWS), GRMReward(model)
    for reward in (remote, local):
        reward.reset(frames[1], ["a", "b", "c"], frames[0])
    for now in frames[2:4]:
        np.testing.assert_allclose(remote.step(now).reward, local.step(now).reward, atol=1e-6)
    for reward in (remote, local):  # some environments restart, others step on
        reward.reset([frames[1][0]], ["a"], [frames[0][0]], envs=[0])
    a, b = remote.step(frames[4][1:], envs=[1, 2]), local.step(frames[4][1:], envs=[1, 2])
    np.testing.assert_allclose(a.progress, b.progress, atol=1e-6)
    np.testing.assert_allclose(remote.progress, local.progress, atol=1e-6)
    np.testing.assert_allclose(a.hops, b.hops, atol=1e-6)
    remote.close()


def test_the_vector_wrapper_runs_against_the_server(server):
    gym = pytest.importorskip("gymnasium")
    rng = np.random.default_rng(3)

    class Cameras(gym.Env):
        observation_space = gym.spaces.Box(0, 1, (1,))
        action_space = gym.spaces.Box(0, 1, (1,))

        def reset(self, seed=None, options=None):
            return np.zeros(1, np.float32), {}

        def step(self, action):
            return np.zeros(1, np.float32), 0.0, False, False, {}

    env = gym.vector.SyncVectorEnv([Cameras, Cameras])
    wrapped = GRMRewardVectorWrapper(env, RemoteGRMReward(server.url), "push", lambda e, o: [pictures(rng)] * 2,
                                     goal=pictures(rng))  # fmt: skip
    wrapped.reset(seed=0)
    _, rewards, *_, info = wrapped.step(np.zeros((2, 1), np.float32))
    assert rewards.shape == (2,) and np.isfinite(rewards).all() and info["grm_progress"].shape == (2,)


def test_metrics_are_prometheus_text(server):
    text = httpx.get(f"{server.url}/metrics").text
    for name in ("grm_requests_total", "grm_request_seconds_bucket", "grm_batch_hops_count", "grm_queue_hops"):
        assert name in text
