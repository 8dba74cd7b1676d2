"""Reading scenario files: typed YAML with errors that name the file and the key."""

from __future__ import annotations

import dataclasses
import functools
import re
import typing
from pathlib import Path
from typing import TypeVar

import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

T = TypeVar("T")


class ScenarioError(ValueError):
    """A scenario file that cannot be read into its schema."""


@functools.cache
def resolve_annotations(schema: type) -> type:
    """Make every field type of a dataclass tree a real type, not a string.

    pydrake.common.yaml reads ``dataclasses.fields(...).type``; in a module with
    ``from __future__ import annotations`` those are strings. Resolving them here
    lets any schema (ours or a user's) be written in either style.
    """
    if not dataclasses.is_dataclass(schema):
        return schema
    hints = typing.get_type_hints(schema)
    for field in dataclasses.fields(schema):
        field.type = hints[field.name]
        for arg in (field.type, *typing.get_args(field.type)):
            if isinstance(arg, type):
                resolve_annotations(arg)
    return schema


def load_scenario(schema: type[T], path: str | Path | None = None, text: str | None = None) -> T:
    """Load ``path`` (or YAML ``text``) into the dataclass ``schema``.

    Keys missing from the YAML keep the schema's defaults; a key that the schema
    does not know is an error naming the key and the file (a misspelt key never
    silently becomes a default).
    """
    if (path is None) == (text is None):
        raise TypeError("give exactly one of path or text")
    source = str(path) if path is not None else "<scenario text>"
    if path is not None:
        try:
            text = Path(path).read_text()
        except OSError as e:
            raise ScenarioError(f"{source}: cannot read scenario file: {e.strerror}") from None
    try:
        yaml.safe_load(text)  # a clear syntax error before Drake's typed loader sees it
    except yaml.constructor.ConstructorError:
        pass  # tags like !ParticleFilter are for the typed loader
    except yaml.YAMLError as e:
        raise ScenarioError(f"{source}: malformed YAML: {e}".replace("\n", " ")) from None
    try:
        return yaml_load_typed(schema=resolve_annotations(schema), data=text or "{}")
    except (RuntimeError, ValueError, TypeError) as e:
        message = str(e)
        m = re.search(r"fields \[(.*)\] were unknown", message)
        if m:
            message = f"unknown key(s) {m.group(1)} for {schema.__name__} (misspelt?)"
        raise ScenarioError(f"{source}: {message}") from None


def dump_scenario(scenario) -> str:
    """The scenario as YAML text that :func:`load_scenario` reads back."""
    assert dataclasses.is_dataclass(scenario)
    return yaml_dump_typed(scenario, schema=resolve_annotations(type(scenario)))
