"""One rendered Metaworld episode: expert, partial or failed, with its ground truth.

    expert            the scripted policy until the simulator reports success and HOLD_FRAMES frames more
    partial:stop      the expert stopped at 30-90% of its success time, then holding still
    partial:drop      (tasks that carry an object) the expert opens the gripper a few frames into the carry
    failure:frozen    the expert stopped within the first 10% of its success time
    failure:wrong-target  the expert acting on object and goal positions shifted 15-25 cm

Partial and failed episodes last as long as the expert's would. The label each
episode gets comes from the simulator afterwards (phases.classify_outcome),
never from the mode that produced it.
"""

from __future__ import annotations

import hashlib
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from grm.pipeline.datagen.metaworld.phases import (
    ObjectMoved,
    SimState,
    classify_outcome,
    keyframe_segments,
    progress,
    track_phases,
)
from grm.pipeline.datagen.metaworld.render import CameraRig
from grm.pipeline.datagen.metaworld.tasks import TASKS, MetaworldTask

HOLD_FRAMES = 10


@dataclass(frozen=True)
class EpisodePlan:
    task: str  # Metaworld environment name
    index: int  # episode number within the task
    mode: str
    seed: int  # drives the scene layout and the mode's random choices
    cameras: tuple[str, ...]
    size: int

    @property
    def key(self) -> str:
        return f"{self.task}-{self.index:04d}"


def plan_episodes(
    tasks: list[str], episodes_per_task: int, modes: list[str], seed: int, cameras: list[str], size: int
) -> list[EpisodePlan]:
    """Episode i of a task takes mode modes[i % len(modes)]; its seed is a hash, so plans never depend on workers."""
    plans = []
    for task in tasks:
        for i in range(episodes_per_task):
            digest = hashlib.sha256(f"{seed}:{task}:{i}".encode()).digest()
            plans.append(
                EpisodePlan(task, i, modes[i % len(modes)], int.from_bytes(digest[:4], "big"), tuple(cameras), size)
            )
    return plans


@dataclass
class Recording:
    plan: EpisodePlan
    variant: str  # e.g. "partial:stop"
    images: dict[str, np.ndarray]  # camera -> (L, H, W, 3) uint8
    states: np.ndarray  # (L, 39) float32: Metaworld's observation
    actions: np.ndarray  # (L, 4) float32
    success: np.ndarray  # (L,) bool: the simulator's flag
    progress: np.ndarray  # (L,) ground-truth progress in [0, 1]
    fps: float  # the simulator's control rate: one frame per step
    keyframes: list[dict] = field(default_factory=list)
    outcome: str = "unknown"

    @property
    def max_progress(self) -> float:
        return float(self.progress.max())


class Scene:
    """A task's environment, policy and camera rig, built once per process."""

    def __init__(self, task: MetaworldTask, size: int):
        import metaworld.policies
        from metaworld.env_dict import ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE

        self.task = task
        self.env = ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE[f"{task.env_name}-goal-observable"](seed=0)
        self.policy = getattr(metaworld.policies, task.policy)()
        self.rig = CameraRig(self.env.model, size)
        self.max_frames = self.env.max_path_length  # stepping past it raises

    def reset(self, seed: int) -> np.ndarray:
        """Reset to the layout drawn from `seed` (Metaworld freezes layouts unless told otherwise)."""
        self.env._freeze_rand_vec, self.env.seeded_rand_vec = False, True
        self.env.seed(seed)
        self.env.reset()
        self.env._freeze_rand_vec = True
        # reset() returns positions from before some bodies were placed; recompute them
        mujoco.mj_forward(self.env.model, self.env.data)
        return self.env._get_obs()

    def expert_success_step(self, seed: int) -> int | None:
        """Steps the expert needs to succeed on this layout (no rendering), None if it never does."""
        obs = self.reset(seed)
        for step in range(1, self.max_frames):
            obs, _, _, _, info = self.env.step(self.policy.get_action(obs))
            if info["success"]:
                return step
        return None


_SCENES: dict[tuple[str, int], Scene] = {}


def scene_for(task: str, size: int) -> Scene:
    """The process's scene for a task at an image size (made on first use)."""
    if (task, size) not in _SCENES:
        _SCENES[(task, size)] = Scene(TASKS[task], size)
    return _SCENES[(task, size)]


Controller = Callable[[int, np.ndarray, np.ndarray], np.ndarray]  # (frame, obs, obs at reset) -> action


def _controller(scene: Scene, plan: EpisodePlan, horizon: int, rng: np.random.Generator) -> tuple[str, Controller]:
    policy = scene.policy
    last_grab = [0.0]

    def hold(grab: float | None = None) -> np.ndarray:
        return np.array([0.0, 0.0, 0.0, last_grab[0] if grab is None else grab], np.float32)

    def expert(obs: np.ndarray) -> np.ndarray:
        action = policy.get_action(obs)
        last_grab[0] = float(action[3])
        return action

    if plan.mode == "expert":
        return "expert", lambda t, obs, start: expert(obs)
    if plan.mode == "partial" and scene.task.grasps and rng.random() < 0.5:
        carried, release_delay, released = ObjectMoved(0.02), int(rng.integers(3, 15)), [None]

        def drop(t: int, obs: np.ndarray, start: np.ndarray) -> np.ndarray:
            if released[0] is None and carried(SimState.read(obs, {}, start)):
                released[0] = t + release_delay
            if released[0] is not None and t >= released[0]:
                return hold(grab=-1.0)
            return expert(obs)

        return "partial:drop", drop
    if plan.mode in ("partial", "failure") and (plan.mode == "partial" or rng.random() < 0.5):
        low, high = (0.3, 0.9) if plan.mode == "partial" else (0.0, 0.1)
        stop = round(rng.uniform(low, high) * horizon)
        return f"{plan.mode}:{'stop' if plan.mode == 'partial' else 'frozen'}", (
            lambda t, obs, start: expert(obs) if t < stop else hold()
        )
    angle, distance = rng.uniform(0, 2 * np.pi), rng.uniform(0.15, 0.25)
    shift = np.array([np.cos(angle) * distance, np.sin(angle) * distance, 0.0])

    def wrong_target(t: int, obs: np.ndarray, start: np.ndarray) -> np.ndarray:
        seen = obs.copy()
        seen[4:7] += shift
        seen[-3:] += shift
        return expert(seen)

    return "failure:wrong-target", wrong_target


def rollout(plan: EpisodePlan) -> Recording:
    """Run and render one episode; deterministic in the plan."""
    scene = scene_for(plan.task, plan.size)
    rng = np.random.default_rng(plan.seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the scripted policies warn about their own gains
        success_step = scene.expert_success_step(plan.seed)
        horizon = success_step if success_step is not None else scene.max_frames
        length = min(horizon + 1 + HOLD_FRAMES, scene.max_frames)
        variant, act = _controller(scene, plan, horizon, rng)
        obs = start = scene.reset(plan.seed)
        info: dict = {}
        images = {camera: [] for camera in plan.cameras}
        states, actions, sims = [], [], []
        for t in range(length):
            for camera, image in scene.rig.render(scene.env.data, list(plan.cameras)).items():
                images[camera].append(image)
            action = np.asarray(act(t, obs, start), np.float32)
            states.append(obs.astype(np.float32))
            actions.append(action)
            sims.append(SimState.read(obs, info, start))
            if t + 1 < length:
                obs, _, _, _, info = scene.env.step(action)
    task = scene.task
    phase_index = track_phases(sims, task.phases)
    gt_progress = progress(sims, phase_index, len(task.phases))
    success = np.array([s.success for s in sims])
    return Recording(
        plan=plan,
        variant=variant,
        images={camera: np.stack(frames) for camera, frames in images.items()},
        states=np.stack(states),
        actions=np.stack(actions),
        success=success,
        progress=gt_progress,
        fps=1.0 / scene.env.dt,
        keyframes=keyframe_segments(phase_index, task.phases),
        outcome=classify_outcome(bool(success[-1]), float(gt_progress.max())),
    )
