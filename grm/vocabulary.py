"""The closed vocabularies every table shares: view names, outcomes, domains, splits."""

# Canonical camera roles. Source cameras are mapped onto these so that a model
# sees the same name for the same viewpoint across datasets.
CANONICAL_VIEWS = (
    "front",  # third-person camera facing the robot (LIBERO agentview)
    "top",  # high/overhead camera looking down at the workspace (ALOHA cam_high, humanoid head)
    "side_left",  # exterior camera on the robot's left (DROID exterior_1)
    "side_right",  # exterior camera on the robot's right (DROID exterior_2)
    "back",
    "wrist",  # single-arm wrist camera
    "left_wrist",
    "right_wrist",
)
# How prompts name each view.
VIEW_NAMES = {
    "front": "front camera", "top": "overhead camera", "side_left": "left side camera",
    "side_right": "right side camera", "back": "rear camera", "wrist": "wrist camera",
    "left_wrist": "left wrist camera", "right_wrist": "right wrist camera",
}  # fmt: skip
# The four pictures of a pair sample: the episode's start and goal references, the BEFORE and AFTER states.
ROLES = ("init", "goal", "before", "after")
OUTCOMES = ("success", "partial", "failure", "unknown")
DOMAINS = ("real", "sim", "human")
SPLITS = ("train", "val", "test")
EPISODE_STATUSES = ("ok", "quarantined")
SOURCE_FORMATS = ("lerobot", "raw_video")
# Where an episode's sub-task keyframes came from, most trusted first.
KEYFRAME_PROVENANCES = ("annotation", "dataset", "proposal", "whole_episode")
STAGE_STATUSES = ("ok", "skipped")  # a per-episode stage result: usable, or skipped with its reason


def check_choice(value: str, allowed: tuple[str, ...], what: str) -> str:
    """Return `value` if it is one of `allowed`, else raise a ValueError listing the valid ones."""
    if value not in allowed:
        raise ValueError(f"{value!r} is not a valid {what} (valid: {', '.join(allowed)})")
    return value
