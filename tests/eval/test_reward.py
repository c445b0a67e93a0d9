"""GRMReward online against the offline curves, batched environments, and the gymnasium wrappers on Metaworld."""

import gymnasium as gym
import numpy as np
import pytest

import grm.pipeline.datagen.metaworld  # noqa: F401  (sets MUJOCO_GL=egl before MuJoCo loads)
from grm.eval.evaluate import EvalConfig, held_out_cases
from grm.eval.perspectives import load_episode_frames, predict_hops, progress_curves
from grm.reward.online import GRMReward, GRMRewardVectorWrapper, GRMRewardWrapper, RewardConfig
from grm.shaping import grm_reward, naive_reward


@pytest.fixture(scope="module")
def episodes(trained):
    """Two held-out episodes' frames every 4th frame, at the model's 32 px and at the stored 48 px."""
    corpus, _, model = trained
    cases = held_out_cases(corpus, EvalConfig())
    frames = [list(range(0, c.episode["n_frames"], 4)) for c in cases]
    small = [load_episode_frames(c.episode, f, 32) for c, f in zip(cases, frames, strict=True)]
    large = [load_episode_frames(c.episode, f, 48) for c, f in zip(cases, frames, strict=True)]
    return model, small, large


def at(ep, t):
    return {v: ep.pictures[v][t] for v in ep.pictures}


@pytest.mark.parametrize("consistency", [True, False])
def test_online_progress_is_the_offline_curve(episodes, consistency):
    model, small, _ = episodes
    ep = small[0]
    offline = progress_curves(ep.frames, predict_hops(model, [ep])[0], alpha=20.0)
    expected = offline.progress["fused+consistency" if consistency else "fused"]
    reward = GRMReward(model, RewardConfig(consistency=consistency, gamma=0.9))
    online = [reward.reset([at(ep, 0)], ep.episode["task"], ep.goal)[0]]
    for t in range(1, len(ep.frames)):
        step = reward.step([at(ep, t)])
        assert step.previous_progress[0] == pytest.approx(online[-1])
        assert step.reward[0] == pytest.approx(grm_reward(online[-1], step.progress[0], 0.9))
        online.append(step.progress[0])
    np.testing.assert_allclose(online, expected, atol=1e-5)
    assert online[-1] > 0.8  # the trained model sees these episodes finish


def test_environments_step_together_as_they_would_alone(episodes):
    model, small, large = episodes
    a, b = small
    together = GRMReward(model)
    together.reset([at(a, 0), at(b, 0), at(a, 0)], [a.episode["task"], b.episode["task"], "a different task"],
                   [a.goal, b.goal, None])  # fmt: skip
    alone = [GRMReward(model) for _ in range(3)]
    tasks = (a.episode["task"], b.episode["task"], "a different task")
    for r, ep, task, goal in zip(alone, (a, b, a), tasks, (a.goal, b.goal, None), strict=True):
        r.reset([at(ep, 0)], task, goal)
    for t in range(1, 6):
        step = together.step([at(a, t), at(b, t), at(a, t)])
        for k, (r, ep) in enumerate(zip(alone, (a, b, a), strict=True)):
            assert step.progress[k] == pytest.approx(r.step([at(ep, t)]).progress[0], abs=1e-5)
    assert np.isnan(step.hops[2, 2]) and not np.isnan(step.hops[2, :2]).any()  # no goal: no backward hop asked
    before = together.progress.copy()
    restarted = together.reset([at(b, 0)], b.episode["task"], b.goal, envs=[0])
    assert together.progress[0] == restarted[0] and together.progress[1:].tolist() == before[1:].tolist()
    step = together.step([at(b, 1)], envs=[0])
    assert step.envs.tolist() == [0] and together.progress[1:].tolist() == before[1:].tolist()
    resized, native = GRMReward(model), GRMReward(model)  # 48 px observations are resized to the model's 32 px
    assert resized.reset([at(large[0], 0)], a.episode["task"], a.goal)[0] == 0.0  # Phi*(s_0) = 0
    native.reset([at(small[0], 0)], a.episode["task"], a.goal)
    assert resized.step([at(large[0], 3)]).progress[0] == pytest.approx(native.step([at(small[0], 3)]).progress[0],
                                                                       abs=0.05)  # fmt: skip
    naive = GRMReward(model, RewardConfig(naive=True))
    naive.reset([at(a, 0)], a.episode["task"], a.goal)
    step = naive.step([at(a, 3)])
    assert step.reward[0] == pytest.approx(naive_reward(step.previous_progress[0], step.progress[0]))


class ScriptedModel:
    """A GRM whose answers are a table: H(before, after) by the marker (pixel value) each picture carries."""

    image_size = None

    def __init__(self, hops: dict[tuple[int, int], float]):
        self.hops, self.asked = hops, []

    def predict(self, samples, batch_size=None):
        keys = [(int(s.images["before"][0][0, 0, 0]), int(s.images["after"][0][0, 0, 0])) for s in samples]
        self.asked += keys
        return np.array([self.hops[k] for k in keys])


def marked(value: int) -> dict[str, np.ndarray]:
    return {"top": np.full((4, 4, 3), value, dtype=np.uint8)}


GOAL = 9  # the goal picture's marker; s_0 .. s_4 carry 0 .. 4
SCRIPT = {(0, 1): 0.25, (1, 2): 0.5, (2, 3): -0.2, (3, 4): 0.5,  # incremental (and (0, 1) is also forward at t = 1)
          (0, 2): 0.6, (0, 3): 0.5, (0, 4): 0.9,  # forward from s_init = s_0
          (GOAL, 1): -0.7, (GOAL, 2): -0.4, (GOAL, 3): -0.5, (GOAL, 4): -0.1}  # fmt: skip


def run_script(script, goal, consistency, gamma=0.9):
    reward = GRMReward(ScriptedModel(script), RewardConfig(consistency=consistency, gamma=gamma, alpha=2.0))
    assert reward.reset([marked(0)], "open the drawer", goal=goal).tolist() == [0.0]  # Phi*(s_0) = 0
    return [reward.step([marked(t)]) for t in range(1, 5)]


def test_a_four_step_episode_by_hand():
    steps = run_script(SCRIPT, marked(GOAL), consistency=False)
    # eq. 8, Phi_t = (Phi_{t-1} + Delta Phi + Phi_F + 1 + H_B) / 3:
    # t1 (0.25 + 0.25 + 0.3) / 3 = 4/15; t2 (4/15 + 11/15 * 0.5 + 0.6 + 0.6) / 3 = 11/18
    # t3 (11/18 - 0.2 * 11/18 + 0.5 + 0.5) / 3 = 67/135; t4 (67/135 + 68/135 * 0.5 + 0.9 + 0.9) / 3 = 344/405
    phi = [4 / 15, 11 / 18, 67 / 135, 344 / 405]
    np.testing.assert_allclose([s.progress[0] for s in steps], phi, atol=1e-12)
    # eq. 14 with gamma 0.9 (no Phi reaches 0.95): 6/25, 17/60, -37/225, 181/675
    np.testing.assert_allclose([s.reward[0] for s in steps], [6 / 25, 17 / 60, -37 / 225, 181 / 675], atol=1e-12)
    checked = run_script(SCRIPT, marked(GOAL), consistency=True)
    # eq. 9-11 with alpha 2: t1 Phi_F 0.25, Phi_B 0.3, D = 0.05 / 0.276, w = exp(-2 D^2) = 0.936470,
    # Phi = 0 + w/2 (0.275 - 0 + 0.25) = 0.245823; afterwards the anchors agree (w = 1): Phi = (Phi + dPhi + mean) / 2
    assert checked[0].weight[0] == pytest.approx(0.936470, abs=1e-6)
    np.testing.assert_allclose([s.progress[0] for s in checked], [0.245823, 0.611456, 0.494582, 0.823646], atol=1e-6)


def test_an_unparsable_answer_holds_phi_online():
    steps = run_script(SCRIPT | {(2, 3): float("nan")}, marked(GOAL), consistency=True)
    assert steps[2].progress[0] == steps[2].previous_progress[0] == steps[1].progress[0]  # held at t3
    assert steps[2].weight[0] == 0.0 and steps[2].reward[0] == pytest.approx(-0.1 * steps[1].progress[0])
    assert steps[3].weight[0] == 1.0 and steps[3].progress[0] > steps[2].progress[0]  # and moves on afterwards


def test_without_a_goal_phi_rises_on_a_successful_episode():
    with pytest.warns(UserWarning, match="no consistency check"):
        steps = run_script(SCRIPT, None, consistency=True)
    # no backward hop is asked; (Phi + dPhi + Phi_F) / 2: 1/4, 49/80, 99/200, 659/800
    np.testing.assert_allclose([s.progress[0] for s in steps], [0.25, 0.6125, 0.495, 0.82375], atol=1e-12)
    assert all(np.isnan(s.hops[0, 2]) for s in steps)
    # the old fallback put forward hops in the backward slot: 1 + 0.25 -> Phi_B = 1, w ~ 0, Phi stuck near 0
    assert steps[-1].progress[0] > 0.8


def test_the_trained_model_sees_progress_rise_without_a_goal(episodes):
    model, small, _ = episodes
    ep = small[0]
    reward = GRMReward(model)
    with pytest.warns(UserWarning, match="no backward perspective"):
        reward.reset([at(ep, 0)], ep.episode["task"])
    progress = [reward.step([at(ep, t)]).progress[0] for t in range(1, len(ep.frames))]
    assert progress[-1] > 0.6 and progress[-1] > progress[len(progress) // 2] > progress[0]


def test_bad_observations_are_named(episodes):
    model, small, _ = episodes
    reward = GRMReward(model)
    with pytest.raises(RuntimeError, match="before reset"):
        reward.step([at(small[0], 1)])
    reward.reset([at(small[0], 0)], "stack the cups")
    with pytest.raises(ValueError, match=r"step of environment 0: views \['top'\]"):
        reward.step([{"top": small[0].pictures["top"][1]}])
    with pytest.raises(ValueError, match="HxWx3 uint8"):
        reward.step([{v: p.astype(np.float32) for v, p in at(small[0], 1).items()}])
    with pytest.raises(ValueError, match="2 observations for 1 environments"):
        reward.step([at(small[0], 1)] * 2)


@pytest.fixture
def metaworld_env():
    """Metaworld environments with a 32 px camera rig (the process's cached scenes: no extra EGL contexts)."""
    from grm.pipeline.datagen.metaworld.rollout import scene_for

    originals = {}  # the cached scenes serve other tests too: leave them as found

    def make(task, max_steps):
        scene = scene_for(task, 32)
        env, env.rig = scene.env, scene.rig
        originals.setdefault(id(env), (env, env.max_path_length))
        env.max_path_length = max_steps  # Metaworld truncates here itself
        return env

    yield make
    for env, steps in originals.values():
        env.max_path_length = steps
        env.reset()


def rendered(env, _observation):
    """The views the GRM looks at: Metaworld's top and gripper cameras as top and wrist."""
    env = env.unwrapped
    images = env.rig.render(env.data, ["topview", "gripperPOV"])
    return {"top": images["topview"], "wrist": images["gripperPOV"]}


def test_the_wrapper_runs_a_gymnasium_loop_on_metaworld(trained, metaworld_env):
    import metaworld.policies

    _, _, model = trained
    policy = metaworld.policies.SawyerReachV3Policy()
    env = GRMRewardWrapper(metaworld_env("reach-v3", 12), GRMReward(model, RewardConfig(gamma=0.95)), "reach the goal",
                           rendered, mode="augment")  # fmt: skip
    observation, info = env.reset(seed=1)
    previous, steps = info["grm_progress"], 0
    truncated = False
    while not truncated:
        observation, reward, terminated, truncated, info = env.step(policy.get_action(observation))
        steps += 1
        assert 0 <= info["grm_progress"] <= 1 and info["grm_previous_progress"] == previous
        shaped = grm_reward(previous, info["grm_progress"], 0.95)
        assert info["grm_reward"] == pytest.approx(shaped) and reward == pytest.approx(shaped + info["env_reward"])
        previous = info["grm_progress"]
    assert steps == 12 and not terminated
    done_at_once = GRMReward(model, RewardConfig(delta=1.0))
    stopping = GRMRewardWrapper(metaworld_env("reach-v3", 12), done_at_once, "reach the goal", rendered,
                                terminate_on_gold=True)  # fmt: skip
    observation, _ = stopping.reset(seed=1)
    _, reward, terminated, _, info = stopping.step(policy.get_action(observation))
    assert terminated and info["grm_gold"] == 1.0  # every Phi counts as done with delta = 1
    with pytest.raises(ValueError, match="mode must be one of"):
        GRMRewardWrapper(metaworld_env("reach-v3", 5), GRMReward(model), "reach", rendered, mode="add")


def test_the_vector_wrapper_restarts_episodes_the_vector_env_resets(trained, metaworld_env):
    _, _, model = trained
    envs = gym.vector.SyncVectorEnv([lambda: metaworld_env("reach-v3", 4), lambda: metaworld_env("push-v3", 6)])

    def pictures(venv, _observations):
        return [rendered(e, None) for e in venv.envs]

    wrapped = GRMRewardVectorWrapper(envs, GRMReward(model), "reach the goal", pictures, mode="augment")
    envs.action_space.seed(0)
    _, info = wrapped.reset(seed=[0, 1])
    assert info["grm_progress"].tolist() == [0.0, 0.0]  # Phi*(s_0) = 0
    for t in range(1, 9):
        previous = info["grm_progress"]
        _, rewards, terminated, truncated, info = wrapped.step(envs.action_space.sample())
        assert np.all((info["grm_progress"] >= 0) & (info["grm_progress"] <= 1)) and not terminated.any()
        np.testing.assert_allclose(rewards, info["grm_reward"] + info["env_reward"])
        assert truncated.tolist() == [t == 4, t == 6]
        restarted = [t == 5, t == 7]  # the vector env resets a sub-environment on the step after it ended
        for k in np.flatnonzero(restarted):
            assert info["grm_reward"][k] == 0 and info["grm_progress"][k] == 0.0  # restarted at Phi*(s_0) = 0
        for k in np.flatnonzero(~np.array(restarted)):  # a stepped sub-environment gets eq. 14 on its own Phi
            assert info["grm_reward"][k] == pytest.approx(grm_reward(previous[k], info["grm_progress"][k], 0.99))
