"""What a HopModel sees: one (task, init, goal, BEFORE, AFTER) sample with its masks, pictures as RGB arrays."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ROLES = ("init", "goal", "before", "after")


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
