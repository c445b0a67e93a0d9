"""What to generate: tasks, episodes, cameras, image size, seed and modes (no simulator imports here)."""

from __future__ import annotations

from dataclasses import dataclass

from grm.pipeline.datagen.metaworld.tasks import resolve_tasks

MODES = ("expert", "partial", "failure")
# Metaworld camera -> the canonical view its images are stored under (observation.images.<view>)
CAMERA_VIEWS = {
    "corner": "front",
    "corner2": "side_left",
    "corner3": "side_right",
    "corner4": "back",
    "topview": "top",
    "behindGripper": "back",
    "gripperPOV": "wrist",
}


@dataclass(frozen=True)
class MetaworldConfig:
    tasks: tuple[str, ...]
    episodes_per_task: int = 6
    cameras: tuple[str, ...] = ("corner", "topview", "gripperPOV")
    size: int = 96  # square images, pixels
    seed: int = 0
    modes: tuple[str, ...] = MODES  # episode i of a task gets modes[i % len(modes)]

    def __post_init__(self):
        resolve_tasks(list(self.tasks))
        if not self.tasks:
            raise ValueError("at least one task is needed")
        unknown = [c for c in self.cameras if c not in CAMERA_VIEWS]
        if unknown or not self.cameras:
            raise ValueError(
                f"unknown Metaworld camera(s) {unknown or '(none given)'} (valid: {', '.join(CAMERA_VIEWS)})"
            )
        views = [CAMERA_VIEWS[c] for c in self.cameras]
        if len(set(views)) != len(views):
            raise ValueError(f"cameras {list(self.cameras)} would share a view ({views}); pick one of each")
        bad_modes = [m for m in self.modes if m not in MODES]
        if bad_modes or not self.modes:
            raise ValueError(f"unknown mode(s) {bad_modes or '(none given)'} (valid: {', '.join(MODES)})")
        if self.episodes_per_task < 1:
            raise ValueError(f"episodes_per_task must be >= 1, got {self.episodes_per_task}")
        if not 16 <= self.size <= 1024 or self.size % 2:
            raise ValueError(f"size must be an even number of pixels in [16, 1024], got {self.size}")

    def params(self) -> dict:
        return {
            "tasks": list(self.tasks),
            "episodes_per_task": self.episodes_per_task,
            "cameras": list(self.cameras),
            "size": self.size,
            "seed": self.seed,
            "modes": list(self.modes),
        }
