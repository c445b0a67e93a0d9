"""Command-line options made from config dataclasses: a field's name, type, default and help are its option's.

A config field declared with `option(...)` becomes `--field-name` on every command
that takes that config (`@options(config=PairConfig)`), so a default and a help text
are written once, in the dataclass, and the command receives the built config.
Options that several commands share (`--corpus`) are defined here, once.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from grm.console import exit_on

CorpusOpt = Annotated[Path, typer.Option("--corpus", "-c", help="Corpus directory.")]
# a str: typer's Path would turn s3://bucket into s3:/bucket
CorpusLocationOpt = Annotated[
    str, typer.Option("--corpus", "-c", help="Corpus (pairs/, frames/): a folder or an fsspec URL (s3://...).")
]


def option(
    default: Any = dataclasses.MISSING,
    *,
    help: str,
    flag: str | None = None,
    min: float | None = None,
    max: float | None = None,
    cli_type: Any = None,
    parse: Callable[[Any], Any] | None = None,
    show: str | None = None,
) -> Any:
    """A config field that is also a command-line option.

    `cli_type` and `parse`: the option's own type and how its value becomes the
    field's (e.g. a comma-separated string for a tuple); `show`: the default as
    the help prints it, where the field's value would read badly.
    """
    metadata = {"help": help, "flag": flag, "min": min, "max": max, "cli_type": cli_type, "parse": parse,
                "show": show}  # fmt: skip
    if isinstance(default, list | dict | set):
        raise TypeError("use a tuple or a frozen default: a mutable default would be shared")
    return dataclasses.field(default=default, metadata={"cli": metadata})


def comma_separated(value: str) -> tuple[str, ...]:
    return tuple(v.strip() for v in value.split(",") if v.strip())


def cli_fields(config: type) -> list[dataclasses.Field]:
    return [f for f in dataclasses.fields(config) if "cli" in f.metadata]


def _parameter(f: dataclasses.Field, hints: dict[str, Any], defaults: dict[str, Any]) -> inspect.Parameter:
    cli = f.metadata["cli"]
    declared = [cli["flag"]] if cli["flag"] else []
    default = defaults.get(f.name, f.default)
    if default is dataclasses.MISSING:
        default = inspect.Parameter.empty  # a required option
    if cli["cli_type"] is not None:  # the option's own form: comma-joined for a tuple, else unset (the field's default)
        default = ",".join(map(str, f.default)) if cli["cli_type"] is str and isinstance(f.default, tuple) else None
    info = typer.Option(*declared, help=cli["help"], min=cli["min"], max=cli["max"],
                        show_default=True if cli["show"] is None else cli["show"])  # fmt: skip
    kind = cli["cli_type"] or hints[f.name]
    return inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY, default=default, annotation=Annotated[kind, info])


def build_config(config: type, values: dict[str, Any]) -> Any:
    """The config from option values (each parsed as its field says); a bad value is a ValueError naming it."""
    kwargs = {}
    for f in cli_fields(config):
        if f.name not in values:
            continue
        value, parse = values[f.name], f.metadata["cli"]["parse"]
        if parse is not None:
            value = f.default if value is None else parse(value)
        kwargs[f.name] = value
    return config(**kwargs)


@dataclasses.dataclass(frozen=True)
class Some:
    """A config's options as one command takes them: only some fields, and this command's own defaults.

    The fields left out keep the dataclass's defaults (the command may `replace` them).
    """

    config: type
    only: tuple[str, ...] | None = None
    defaults: dict[str, Any] = dataclasses.field(default_factory=dict)

    def fields(self) -> list[dataclasses.Field]:
        fields = cli_fields(self.config)
        if self.only is None:
            return fields
        if unknown := sorted(set(self.only) - {f.name for f in fields}):
            raise TypeError(f"{self.config.__name__} has no options {unknown}")
        return [f for f in fields if f.name in self.only]


def options(**configs: type | Some) -> Callable[[Callable], Callable]:
    """Decorate a command: each `name=ConfigClass` replaces the parameter `name` by the config's options.

    The command is called with `name` set to the config built from them;
    `name=Some(ConfigClass, only=..., defaults=...)` takes some of its options,
    with this command's defaults. Option names must be unique across the
    configs and the command's own parameters.
    """
    specs = {name: c if isinstance(c, Some) else Some(c) for name, c in configs.items()}

    def decorate(command: Callable) -> Callable:
        signature = inspect.signature(command, eval_str=True)
        own = [p for p in signature.parameters.values() if p.name not in specs]
        generated = []
        for spec in specs.values():
            hints = typing.get_type_hints(spec.config, include_extras=False)
            generated += [_parameter(f, hints, spec.defaults) for f in spec.fields()]
        names = [p.name for p in own + generated]
        if len(set(names)) != len(names):
            raise TypeError(f"{command.__name__}: option names repeat across its configs: {sorted(names)}")

        @functools.wraps(command)
        def run(**values: Any) -> Any:
            with exit_on(ValueError):
                built = {
                    name: build_config(spec.config, {f.name: values.pop(f.name) for f in spec.fields()})
                    for name, spec in specs.items()
                }
            return command(**values, **built)

        run.__signature__ = signature.replace(parameters=[*own, *generated])
        return run

    return decorate
