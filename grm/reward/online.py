"""The GRM as an RL reward: consistency-checked progress online, shaped to leave the optimal policy unchanged.

`GRMReward` keeps, per environment, the task, s_init, the goal and Phi(s), with
Phi*(s_0) = 0 at reset (the paper's rule, after eq. 5). Each `step` asks the model
for the hops of every environment in one batch (incremental s -> s', forward
s_init -> s', and backward s_goal -> s' where there is a goal), updates Phi with
the conservative rule of eq. 9-11 (or the plain fusion of eq. 8) and returns
r = r_gold + gamma Phi(s') - Phi(s) (eq. 13-14). Without a goal picture only the
incremental and forward perspectives exist: the fusion is their mean and the
consistency check, which compares the forward and backward anchors, is off
(grm/fusion.py). An unparsable answer holds Phi, with the same rule as the offline
curves. The naive r = Phi(s') - Phi(s) is there to measure the semantic trap, not
to train with.

`GRMRewardWrapper` and `GRMRewardVectorWrapper` put it under a gymnasium
environment; `pictures` turns an observation into {canonical view: HxWx3 uint8}.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import gymnasium as gym
import numpy as np

from grm.fusion import PAPER_LIBERO_ALPHA, START_PROGRESS, answered, consistent_step, fused_step
from grm.models.hop_model import HopModel
from grm.models.samples import PairSample, Pictures, hop_sample
from grm.shaping import DEFAULT_DELTA, gold_reward, grm_reward, naive_reward

REWARD_MODES = ("replace", "augment")  # the wrapper's reward: the GRM's alone, or added to the environment's


@dataclass(frozen=True)
class RewardConfig:
    gamma: float = 0.99  # the RL algorithm's discount: shaping is policy-invariant only with the same gamma
    delta: float = DEFAULT_DELTA  # r_gold = 1 once Phi(s') >= 1 - delta
    alpha: float = PAPER_LIBERO_ALPHA  # consistency sensitivity (eq. 10)
    eps: float = 1e-3
    consistency: bool = True  # eq. 9-11; False: the plain fusion of eq. 8 (without a goal the check is off anyway)
    naive: bool = False  # r = Phi(s') - Phi(s), the semantic trap (for comparison)
    batch_size: int | None = None  # hops per model call; None: the model's own default


@dataclass
class RewardStep:
    """One step of every stepped environment, arrays in the order of `envs`."""

    envs: np.ndarray
    reward: np.ndarray
    progress: np.ndarray  # Phi(s')
    previous_progress: np.ndarray  # Phi(s)
    gold: np.ndarray  # r_gold
    weight: np.ndarray  # consistency weight w (1 without the check, 0 where the model gave no usable hop)
    hops: np.ndarray  # (n, 3): incremental, forward, backward; NaN where the model gave no usable answer (or, for
    # backward, where the environment has no goal picture: never asked)


_ONE_GOAL = (dict, type(None))  # a goal picture set shared by every environment, or none


def _per_env(value: Any, single: type | tuple[type, ...], n: int) -> list:
    """One entry per environment: `value` repeated `n` times if it is a `single` (one for all), else as a list."""
    return [value] * n if isinstance(value, single) else list(value)


def fit_pictures(observation: Pictures, views: Sequence[str], image_size: int | None, what: str) -> Pictures:
    """`observation` checked (the `views` expected, if any; HxWx3 uint8) and resized to the model's square size."""
    if views and sorted(observation) != sorted(views):
        raise ValueError(f"{what}: views {sorted(observation)}, expected {sorted(views)} as at reset")
    out = {}
    for view, picture in observation.items():
        picture = np.asarray(picture)
        if picture.ndim != 3 or picture.shape[2] != 3 or picture.dtype != np.uint8:
            raise ValueError(f"{what}: view {view!r} must be an HxWx3 uint8 picture, got {picture.dtype} "
                             f"{picture.shape}")  # fmt: skip
        if image_size and picture.shape[:2] != (image_size, image_size):
            picture = cv2.resize(picture, (image_size, image_size), interpolation=cv2.INTER_AREA)
        out[view] = picture
    return out


@dataclass
class PlannedStep:
    """A step whose hops are still to be predicted: `samples`, and where each answer lands in the (n, 3) hops."""

    envs: np.ndarray
    after: list[Pictures]
    samples: list[PairSample]
    asked: list[tuple[int, int]]


class GRMReward:
    """Dense reward for `n` environments at once from a HopModel (compact or VLM)."""

    def __init__(self, model: HopModel, config: RewardConfig = RewardConfig(), image_size: int | None = None):
        self.model, self.config = model, config
        self.image_size = image_size or model.image_size
        self.tasks: list[str] = []
        self.init: list[Pictures] = []
        self.goal: list[Pictures | None] = []
        self.last: list[Pictures] = []
        self.progress = np.zeros(0)
        self.views: list[str] = []

    @property
    def num_envs(self) -> int:
        return len(self.tasks)

    def _pictures(self, observation: Pictures, what: str) -> Pictures:
        return fit_pictures(observation, self.views, self.image_size, what)

    def _hop_samples(self, envs: Sequence[int], after: list[Pictures], before: list[Pictures]):
        """Samples for before -> after, init -> after and goal -> after (never asked without a goal), and their
        (row, column) in the step's (len(envs), 3) hops."""
        samples, asked = [], []
        for k, i in enumerate(envs):
            init, goal, task = self.init[i], self.goal[i], self.tasks[i]
            samples.append(hop_sample(task, self.views, init, goal, before[k], after[k]))
            samples.append(hop_sample(task, self.views, init, goal, init, after[k]))
            if goal is not None:
                samples.append(hop_sample(task, self.views, init, goal, goal, after[k]))
            asked += [(k, 0), (k, 1), *([(k, 2)] if goal is not None else [])]
        return samples, asked

    def _has_goal(self, envs: Sequence[int]) -> np.ndarray:
        return np.array([self.goal[i] is not None for i in envs], dtype=bool)

    def _update(self, previous: np.ndarray, hops: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Phi(s'), w); an environment with an unusable hop keeps its Phi (weight 0): grm/fusion.py's rule."""
        c = self.config
        if c.consistency:
            return consistent_step(previous, hops[:, 0], hops[:, 1], hops[:, 2], c.alpha, c.eps, goal=goal)
        progress = fused_step(previous, hops[:, 0], hops[:, 1], hops[:, 2], goal=goal)
        return progress, np.where(answered(hops[:, 0], hops[:, 1], np.where(goal, hops[:, 2], 0.0)), 1.0, 0.0)

    def reset(self, observations: Sequence[Pictures], tasks: str | Sequence[str],
              goal: Pictures | Sequence[Pictures | None] | None = None,
              envs: Sequence[int] | None = None) -> np.ndarray:  # fmt: skip
        """Start episodes from `observations` (s_init, so Phi*(s_0) = 0). `envs=None` (re)starts all of them.

        `goal`: one goal picture set for all, one per environment, or None to use no
        goal (for models trained with context dropout): then only the incremental and
        forward perspectives are used and the consistency check is off.
        """
        n = len(observations)
        tasks, goals = _per_env(tasks, str, n), _per_env(goal, _ONE_GOAL, n)
        if len(tasks) != n or len(goals) != n:
            raise ValueError(f"reset: {n} observations but {len(tasks)} tasks and {len(goals)} goals")
        if envs is None:
            envs = list(range(n))
            self.tasks, self.init, self.goal, self.last = [""] * n, [{}] * n, [None] * n, [{}] * n
            self.progress, self.views = np.zeros(n), sorted(observations[0]) if n else []
        elif len(envs) != n or any(not 0 <= i < self.num_envs for i in envs):
            raise ValueError(f"reset: envs {list(envs)} must name {n} of the {self.num_envs} environments")
        for i, observation, task, one_goal in zip(envs, observations, tasks, goals, strict=True):
            self.tasks[i] = task
            self.init[i] = self.last[i] = self._pictures(observation, f"reset of environment {i}")
            self.goal[i] = None if one_goal is None else self._pictures(one_goal, f"goal of environment {i}")
        if self.config.consistency and not self._has_goal(envs).all():
            warnings.warn("GRMReward: no goal picture, so no backward perspective and no consistency check: "
                          "progress is the mean of the incremental and forward perspectives", stacklevel=2)  # fmt: skip
        self.progress[list(envs)] = START_PROGRESS  # Phi*(s_0) = 0: nothing to ask the model
        return np.full(len(envs), START_PROGRESS)

    def step(self, observations: Sequence[Pictures], envs: Sequence[int] | None = None) -> RewardStep:
        """Reward for moving to `observations` (s') in each environment (`envs`: a subset, in that order).

        One batched prediction for every environment; a hop is NaN where the model gave no usable answer.
        """
        planned = self.plan_step(observations, envs)
        predicted = self.model.predict(planned.samples, self.config.batch_size) if planned.samples else np.zeros(0)
        return self.finish_step(planned, predicted)

    def plan_step(self, observations: Sequence[Pictures], envs: Sequence[int] | None = None) -> PlannedStep:
        """The checked observations and the hops `step` asks for; nothing changes until `finish_step`."""
        envs = np.arange(self.num_envs) if envs is None else np.asarray(envs, dtype=int)
        if not self.num_envs:
            raise RuntimeError("GRMReward.step before reset")
        if len(observations) != len(envs):
            raise ValueError(f"step: {len(observations)} observations for {len(envs)} environments")
        if any(not 0 <= i < self.num_envs for i in envs):
            raise ValueError(f"step: envs {envs.tolist()} must name some of the {self.num_envs} environments")
        after = [self._pictures(o, f"step of environment {i}") for i, o in zip(envs, observations, strict=True)]
        samples, asked = self._hop_samples(envs, after, before=[self.last[i] for i in envs])
        return PlannedStep(envs, after, samples, asked)

    def finish_step(self, planned: PlannedStep, predicted: np.ndarray) -> RewardStep:
        """Phi, weights and rewards from the predicted hops of `planned.samples` (in their order)."""
        envs = planned.envs
        hops = np.full((len(envs), 3), np.nan)
        if planned.asked:
            rows, columns = np.array(planned.asked).T
            hops[rows, columns] = predicted
        previous = self.progress[envs]
        progress, weight = self._update(previous, hops, self._has_goal(envs))
        c = self.config
        reward = naive_reward(previous, progress) if c.naive else grm_reward(previous, progress, c.gamma, c.delta)
        self.progress[envs] = progress
        for i, a in zip(envs, planned.after, strict=True):
            self.last[i] = a
        return RewardStep(envs, reward, progress, previous, gold_reward(progress, c.delta), weight, hops)


def _step_info(step: RewardStep, k: int, env_reward: float) -> dict[str, Any]:
    return {"grm_progress": float(step.progress[k]), "grm_previous_progress": float(step.previous_progress[k]),
            "grm_reward": float(step.reward[k]), "grm_gold": float(step.gold[k]),
            "grm_weight": float(step.weight[k]), "env_reward": float(env_reward)}  # fmt: skip


class GRMRewardWrapper(gym.Wrapper):
    """One environment whose reward comes from (or is added to) the GRM; Phi and its parts land in `info`.

    `pictures(env, observation)` renders the views the GRM looks at. With
    `terminate_on_gold`, reaching Phi >= 1 - delta ends the episode (for robots
    without a success detector).
    """

    def __init__(self, env: gym.Env, reward: GRMReward, task: str, pictures: Callable[[gym.Env, Any], Pictures],
                 goal: Pictures | None = None, mode: str = "replace", terminate_on_gold: bool = False):  # fmt: skip
        super().__init__(env)
        if mode not in REWARD_MODES:
            raise ValueError(f"mode must be one of {', '.join(REWARD_MODES)}, got {mode!r}")
        self.grm, self.task, self.pictures, self.goal = reward, task, pictures, goal
        self.mode, self.terminate_on_gold = mode, terminate_on_gold

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        progress = self.grm.reset([self.pictures(self.env, observation)], self.task, self.goal)
        return observation, {**info, "grm_progress": float(progress[0])}

    def step(self, action):
        observation, env_reward, terminated, truncated, info = self.env.step(action)
        step = self.grm.step([self.pictures(self.env, observation)])
        reward = float(step.reward[0]) + (float(env_reward) if self.mode == "augment" else 0.0)
        terminated = bool(terminated) or (self.terminate_on_gold and bool(step.gold[0]))
        return observation, reward, terminated, truncated, {**info, **_step_info(step, 0, env_reward)}


class GRMRewardVectorWrapper(gym.vector.VectorWrapper):
    """A vector environment (next-step autoreset) rewarded by the GRM, all sub-environments in one batch.

    `pictures(envs, observations)` gives one picture set per sub-environment. A
    sub-environment that ended is reset by the vector env on the following step;
    that step restarts its GRM episode and rewards 0. `info["grm_progress"]`
    holds Phi(s') for every sub-environment.
    """

    def __init__(self, env: gym.vector.VectorEnv, reward: GRMReward, tasks: str | Sequence[str],
                 pictures: Callable[[gym.vector.VectorEnv, Any], list[Pictures]],
                 goal: Pictures | Sequence[Pictures | None] | None = None, mode: str = "replace"):  # fmt: skip
        super().__init__(env)
        autoreset = env.metadata.get("autoreset_mode", gym.vector.AutoresetMode.NEXT_STEP)
        if autoreset != gym.vector.AutoresetMode.NEXT_STEP:
            raise ValueError(f"GRMRewardVectorWrapper needs next-step autoreset, the vector env uses {autoreset}")
        if mode not in REWARD_MODES:
            raise ValueError(f"mode must be one of {', '.join(REWARD_MODES)}, got {mode!r}")
        self.grm, self.tasks, self.pictures, self.goal, self.mode = reward, tasks, pictures, goal, mode
        self._ended = np.zeros(env.num_envs, dtype=bool)

    def reset(self, **kwargs):
        observations, info = self.env.reset(**kwargs)
        self._ended[:] = False
        progress = self.grm.reset(self.pictures(self.env, observations), self.tasks, self.goal)
        return observations, {**info, "grm_progress": progress.copy()}

    def step(self, actions):
        observations, env_rewards, terminated, truncated, info = self.env.step(actions)
        pictures = self.pictures(self.env, observations)
        restarted, stepped = np.flatnonzero(self._ended), np.flatnonzero(~self._ended)
        grm = np.zeros(self.num_envs)
        if restarted.size:
            tasks, goals = _per_env(self.tasks, str, self.num_envs), _per_env(self.goal, _ONE_GOAL, self.num_envs)
            self.grm.reset([pictures[i] for i in restarted], [tasks[i] for i in restarted],
                           [goals[i] for i in restarted], envs=restarted)  # fmt: skip
        if stepped.size:
            grm[stepped] = self.grm.step([pictures[i] for i in stepped], envs=stepped).reward
        rewards = grm + (np.asarray(env_rewards, dtype=float) if self.mode == "augment" else 0.0)
        self._ended = np.asarray(terminated) | np.asarray(truncated)
        info = {**info, "grm_progress": self.grm.progress.copy(), "grm_reward": grm, "env_reward": env_rewards}
        return observations, rewards, terminated, truncated, info
