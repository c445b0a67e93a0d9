"""Catalog files: YAML lists of sources, checked with the file and line of every mistake.

splits: {val: 0.05, test: 0.05}      # optional
sources:
  - name: robo-dopamine-example       # prefixes episode ids: keep it stable
    format: raw_video                 # lerobot | raw_video
    root: ../data/robo-dopamine-example   # relative to this file; ~ and $VARS expand
    views: {cam_high: top, cam_left_wrist: left_wrist}
    domain: real                      # real | sim | human
    embodiment: aloha-bimanual
    weight: 1.0
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import yaml

from grm.pipeline.datagen.metaworld.config import MetaworldConfig
from grm.pipeline.ingest.source import SourceSpec
from grm.splits import SplitFractions
from grm.vocabulary import CANONICAL_VIEWS, DOMAINS, OUTCOMES, SOURCE_FORMATS


class CatalogError(ValueError):
    """A catalog file is wrong; the message starts with FILE:LINE."""


SOURCE_KEYS = {f.name for f in fields(SourceSpec)} | {"generate"}
REQUIRED_KEYS = ("name", "format", "root")
CHOICES = {"format": SOURCE_FORMATS, "domain": DOMAINS, "outcome": OUTCOMES}
METAWORLD_KEYS = {f.name for f in fields(MetaworldConfig)}
NUMBER = (int, float)
KINDS = {bool: "a boolean", int: "a number", float: "a number", str: "a string", list: "a list", dict: "a mapping"}


def _kind(value: Any) -> str:
    """What a YAML value is, in the words of the catalog's documentation."""
    return "null" if value is None else KINDS.get(type(value), type(value).__name__)


def _expected(kind: type | tuple[type, ...]) -> str:
    return " or ".join(dict.fromkeys(KINDS[k] for k in (kind if isinstance(kind, tuple) else (kind,))))


@dataclass(frozen=True)
class Catalog:
    path: Path
    sources: list[SourceSpec]
    splits: SplitFractions | None  # None: the catalog leaves it to the command line
    generators: dict[str, MetaworldConfig]  # source name -> how to make its dataset when missing


class _Reader:
    """Walks composed YAML nodes so that every error can point at its line."""

    def __init__(self, path: Path):
        self.path = path
        self._constructor = yaml.SafeLoader("")

    def error(self, node: yaml.Node, message: str) -> CatalogError:
        return CatalogError(f"{self.path}:{node.start_mark.line + 1}: {message}")

    def value(self, node: yaml.Node) -> Any:
        try:
            return self._constructor.construct_object(node, deep=True)
        except yaml.MarkedYAMLError as exc:  # e.g. a list or mapping used as a key
            mark = exc.problem_mark or node.start_mark
            raise CatalogError(f"{self.path}:{mark.line + 1}: {exc.problem}") from exc

    def mapping(self, node: yaml.Node, what: str, allowed: set[str]) -> dict[str, tuple[yaml.Node, yaml.Node]]:
        if not isinstance(node, yaml.MappingNode):
            raise self.error(node, f"{what} must be a mapping")
        out = {}
        for key_node, value_node in node.value:
            key = self.value(key_node)
            if not isinstance(key, str):
                raise self.error(key_node, f"keys of {what} must be strings, got {key!r} ({_kind(key)})")
            if key not in allowed:
                raise self.error(key_node, f"unknown key {key!r} in {what} (valid: {', '.join(sorted(allowed))})")
            if key in out:
                raise self.error(key_node, f"duplicate key {key!r} in {what}")
            out[key] = (key_node, value_node)
        return out

    def typed(self, node: yaml.Node, kind: type | tuple[type, ...], what: str) -> Any:
        value = self.value(node)
        if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
            raise self.error(node, f"{what} must be {_expected(kind)}, got {value!r} ({_kind(value)})")
        return value

    def number(self, node: yaml.Node, what: str) -> float:
        value = float(self.typed(node, NUMBER, what))
        if not math.isfinite(value):
            raise self.error(node, f"{what} must be a finite number, got {value}")
        return value

    def str_list(self, node: yaml.Node, what: str) -> list[str]:
        value = self.value(node)
        if not isinstance(value, list):
            raise self.error(node, f"{what} must be a list of strings, got {value!r} ({_kind(value)})")
        for i, item in enumerate(value):
            if not isinstance(item, str):
                raise self.error(
                    node.value[i], f"{what} must be a list of strings; item {i + 1} is {item!r} ({_kind(item)})"
                )
        return value

    def str_mapping(self, node: yaml.Node, what: str) -> dict[str, str]:
        if not isinstance(node, yaml.MappingNode):
            raise self.error(node, f"{what} must map strings to strings, got {_kind(self.value(node))}")
        out = {}
        for key_node, value_node in node.value:
            key = self.typed(key_node, str, f"a key of {what}")
            out[key] = self.typed(value_node, str, f"{what} {key!r}")
        return out


def _resolve_root(raw: str, catalog_dir: Path) -> Path:
    root = Path(os.path.expandvars(os.path.expanduser(raw)))
    return (root if root.is_absolute() else catalog_dir / root).resolve()


def _generator(reader: _Reader, node: yaml.Node) -> MetaworldConfig:
    entries = reader.mapping(node, "generate", {"metaworld"})
    if not entries:
        raise reader.error(node, "generate needs a generator (metaworld)")
    config_node = entries["metaworld"][1]
    kwargs: dict[str, Any] = {}
    for key, (_, value_node) in reader.mapping(config_node, "metaworld generator", METAWORLD_KEYS).items():
        if key in ("tasks", "cameras", "modes"):
            kwargs[key] = tuple(reader.str_list(value_node, key))
        else:
            kwargs[key] = reader.typed(value_node, int, key)
    try:
        return MetaworldConfig(**kwargs)
    except (TypeError, ValueError) as exc:
        raise reader.error(config_node, f"metaworld generator: {exc}") from exc


def _source(reader: _Reader, node: yaml.Node, roots: dict[str, Path]) -> tuple[SourceSpec, MetaworldConfig | None]:
    entries = reader.mapping(node, "source", SOURCE_KEYS)
    for key in REQUIRED_KEYS:
        if key not in entries:
            raise reader.error(node, f"source is missing required key {key!r}")
    kwargs: dict[str, Any] = {}
    generator = None
    for key, (_, value_node) in entries.items():
        if key == "generate":
            generator = _generator(reader, value_node)
        elif key == "views":
            views = reader.str_mapping(value_node, "views")
            for camera, view in views.items():
                if view not in CANONICAL_VIEWS:
                    raise reader.error(
                        value_node,
                        f"camera {camera!r}: {view!r} is not a canonical view ({', '.join(CANONICAL_VIEWS)})",
                    )
            kwargs[key] = views
        elif key == "task_variants":
            if not isinstance(value_node, yaml.MappingNode):
                raise reader.error(value_node, "task_variants must map a task to a list of paraphrases")
            kwargs[key] = {
                reader.typed(task_node, str, "a task of task_variants"): reader.str_list(
                    paraphrases, "the paraphrases of a task in task_variants"
                )
                for task_node, paraphrases in value_node.value
            }
        elif key == "task_keys":
            kwargs[key] = tuple(reader.str_list(value_node, key))
        elif key == "weight":
            kwargs[key] = reader.number(value_node, key)
            if kwargs[key] <= 0:
                raise reader.error(value_node, f"weight must be positive, got {kwargs[key]:g}")
        else:
            kwargs[key] = reader.typed(value_node, str, key)
            if key in CHOICES and kwargs[key] not in CHOICES[key]:
                raise reader.error(value_node, f"{key} {kwargs[key]!r} is not one of {', '.join(CHOICES[key])}")
    name = kwargs["name"]
    root_node = entries["root"][1]
    root = roots.get(name) or _resolve_root(kwargs["root"], reader.path.parent)
    if generator is not None and kwargs["format"] != "lerobot":
        raise reader.error(entries["generate"][0], f"source {name!r}: a generated source has format lerobot")
    if generator is None and not root.exists():
        raise reader.error(root_node, f"source {name!r}: root {root} does not exist")
    kwargs["root"] = root
    try:
        return SourceSpec(**kwargs), generator
    except ValueError as exc:
        raise reader.error(node, f"source {name!r}: {exc}") from exc


def load_catalog(path: Path, roots: dict[str, Path] | None = None) -> Catalog:
    """Parse and check a catalog; `roots` replaces the root of the sources it names (e.g. a local copy)."""
    roots = {name: Path(p).expanduser().resolve() for name, p in (roots or {}).items()}
    try:
        data = path.read_bytes()
        document = yaml.compose(data.decode("utf-8"), Loader=yaml.SafeLoader)
    except OSError as exc:
        raise CatalogError(f"{path}: cannot read catalog ({exc})") from exc
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise CatalogError(
            f"{path}:{line}: not UTF-8 text (byte 0x{data[exc.start]:02x}); save the catalog as UTF-8"
        ) from exc
    except yaml.MarkedYAMLError as exc:
        line = exc.problem_mark.line + 1 if exc.problem_mark else 0
        raise CatalogError(f"{path}:{line}: invalid YAML ({exc.problem})") from exc
    if document is None:
        raise CatalogError(f"{path}:1: empty catalog (expected a `sources:` list)")
    reader = _Reader(path)
    top = reader.mapping(document, "catalog", {"sources", "splits"})
    if "sources" not in top:
        raise reader.error(document, "catalog has no `sources:` list")
    sources_node = top["sources"][1]
    if not isinstance(sources_node, yaml.SequenceNode) or not sources_node.value:
        raise reader.error(sources_node, "`sources` must be a non-empty list")
    specs, seen, generators = [], {}, {}
    for node in sources_node.value:
        spec, generator = _source(reader, node, roots)
        if spec.name in seen:
            raise reader.error(node, f"source name {spec.name!r} already used on line {seen[spec.name]}")
        seen[spec.name] = node.start_mark.line + 1
        specs.append(spec)
        if generator is not None:
            generators[spec.name] = generator
    splits = None
    if "splits" in top:
        node = top["splits"][1]
        entries = reader.mapping(node, "splits", {"val", "test"})
        fractions = {k: reader.number(v, f"splits.{k}") for k, (_, v) in entries.items()}
        try:
            splits = SplitFractions(**fractions)
        except ValueError as exc:
            raise reader.error(node, str(exc)) from exc
    return Catalog(path, specs, splits, generators)
