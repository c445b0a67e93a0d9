"""What a HopModel sees: one (task, init, goal, BEFORE, AFTER) sample with its masks, pictures as RGB arrays."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

Pictures = dict[str, np.ndarray]  # view -> one HxWx3 picture


@dataclass
class PairSample:
    task: str  # the wording shown (canonical task or a paraphrase)
    views: list[str]  # canonical view names, in this sample's order
    view_mask: list[bool]  # False: the view is hidden from the model
    init_visible: bool  # context dropout / a no-goal evaluation
    goal_visible: bool
    images: dict[str, list[np.ndarray]]  # role -> one HxWx3 uint8 picture per view
    hop: float | None = None  # the label, when known
    pair_id: str = ""

    def shown(self, role: str) -> list[tuple[str, np.ndarray]]:
        """(view, picture) pairs the model may look at for a role."""
        if (role == "init" and not self.init_visible) or (role == "goal" and not self.goal_visible):
            return []
        return [(v, im) for v, im, keep in zip(self.views, self.images[role], self.view_mask, strict=True) if keep]


def hop_sample(task: str, views: list[str], init: Pictures, goal: Pictures | None, before: Pictures,
               after: Pictures) -> PairSample:  # fmt: skip
    """The sample asking for H(before, after), every view shown; `goal=None` hides the goal from the model."""
    shown_goal = goal or init  # a hidden goal still needs a picture of the right shape; it is masked out
    return PairSample(
        task=task, views=views, view_mask=[True] * len(views), init_visible=True, goal_visible=goal is not None,
        images={"init": [init[v] for v in views], "goal": [shown_goal[v] for v in views],
                "before": [before[v] for v in views], "after": [after[v] for v in views]},
    )  # fmt: skip
