"""What a data source is: where it lives, how its cameras map to views, what it is."""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from grm.columns import ColumnRef
from grm.vocabulary import CANONICAL_VIEWS, DOMAINS, OUTCOMES, SOURCE_FORMATS, check_choice

SOURCE_NAME = re.compile(r"^[a-z0-9][a-z0-9_.-]*$")


class SourceError(RuntimeError):
    """A whole source cannot be read (not a dataset, a mapped camera that does not exist...)."""


def is_utf8(name: str) -> bool:
    """Whether a file name decoded by the OS is valid UTF-8 (corpus tables can only store such names)."""
    try:
        name.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def shown_name(name: str) -> str:
    """A file name with the bytes that are not UTF-8 written as \\xNN, storable and printable."""
    return name.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")


@dataclass(frozen=True)
class SourceSpec:
    name: str  # becomes the prefix of every episode_id: keep it stable
    format: str  # "lerobot" | "raw_video"
    root: Path
    views: dict[str, str] = field(default_factory=dict)  # camera key -> canonical view; empty: infer
    domain: str = "real"
    embodiment: str = "unknown"
    weight: float = 1.0  # mix weight used when pairs are drawn from several sources
    task: str | None = None  # replaces every episode's task text
    task_variants: dict[str, list[str]] = field(default_factory=dict)  # task -> extra paraphrases
    task_keys: tuple[str, ...] = ()  # LeRobot per-frame language columns, first non-empty wins
    success_key: str | None = None  # LeRobot column with the episode's success flag
    outcome: str = "unknown"  # outcome of episodes whose dataset says nothing about success
    episode_glob: str = "episode_*"  # raw_video: episode directories under root
    # LeRobot columns that keyframe proposals read, e.g. action[6] and observation.state[0:3]
    gripper_key: str | None = None  # how open the gripper is
    ee_position_key: str | None = None  # where the end effector is

    def __post_init__(self):
        if not SOURCE_NAME.match(self.name):
            raise ValueError(f"source name {self.name!r} must match {SOURCE_NAME.pattern} (it prefixes episode ids)")
        check_choice(self.format, SOURCE_FORMATS, "source format")
        check_choice(self.domain, DOMAINS, "domain")
        check_choice(self.outcome, OUTCOMES, "outcome")
        for camera, view in self.views.items():
            check_choice(view, CANONICAL_VIEWS, f"canonical view (camera {camera!r})")
        if len(set(self.views.values())) != len(self.views):
            raise ValueError(f"source {self.name!r}: two cameras map to the same view in {self.views}")
        for key in (self.gripper_key, self.ee_position_key):
            if key is not None:
                ColumnRef.parse(key)
        if not (self.weight > 0 and math.isfinite(self.weight)):
            raise ValueError(f"source {self.name!r}: weight must be a positive finite number, got {self.weight}")

    def params(self) -> dict[str, Any]:
        """JSON-able description, recorded in the manifest."""
        out = asdict(self)
        out["root"] = str(self.root)
        out["task_keys"] = list(self.task_keys)
        return out

    def view_of(self, camera: str) -> str | None:
        """The canonical view of a source camera: the mapping, else a name that already is canonical.

        `observation.images.front` and `front.mp4` both infer `front`; with a mapping,
        unmapped cameras are left out.
        """
        if self.views:
            return self.views.get(camera)
        short = camera.removeprefix("observation.images.")
        return short if short in CANONICAL_VIEWS else None


def source_reader(read: Callable[[SourceSpec], list]) -> Callable[[SourceSpec], list]:
    """A source reader whose unforeseen failure fails its source with the root and the cause, never a traceback."""

    @functools.wraps(read)
    def guarded(spec: SourceSpec) -> list:
        if not is_utf8(str(spec.root)):
            raise SourceError(f"{shown_name(str(spec.root))}: the root's path is not valid UTF-8; rename it")
        try:
            return read(spec)
        except SourceError:
            raise
        except Exception as exc:  # a reader bug or an odd dataset must not stop the other sources
            raise SourceError(f"{spec.root}: cannot read the source ({type(exc).__name__}: {exc})") from exc

    return guarded
