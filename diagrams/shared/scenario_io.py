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

from intentsim.systems.shared.yaml_loader import StrictLoader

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


class _TagTolerantLoader(StrictLoader):
    """:class:`~intentsim.systems.shared.yaml_loader.StrictLoader` that keeps
    ``!Tag {...}`` nodes as ``(tag, value)``."""


def _construct_tagged(loader, tag_suffix, node):
    if isinstance(node, yaml.MappingNode):
        value = loader.construct_mapping(node, deep=True)
    elif isinstance(node, yaml.SequenceNode):
        value = loader.construct_sequence(node, deep=True)
    else:
        value = loader.construct_scalar(node)
    return ("!" + tag_suffix, value)


_TagTolerantLoader.add_multi_constructor("!", _construct_tagged)


def _describe(value) -> str:
    text = repr(value)
    return text if len(text) < 40 else text[:37] + "..."


def check_tree(data, schema, where: str = "") -> None:
    """Check parsed YAML against a schema; a ValueError names the offending key.

    Catches what pydrake's typed loader reports without a key (a scalar where a
    section belongs, a word where a number belongs, an unknown key deep in a
    tree). Types it does not know are left to the loader.
    """
    origin = typing.get_origin(schema)
    args = typing.get_args(schema)
    key = where or "the file"
    if origin is typing.Union:
        if isinstance(data, tuple):  # a tagged choice: check against the named option
            tag, value = data
            for option in args:
                if getattr(option, "__name__", None) == tag[1:]:
                    return check_tree(value, option, where)
            names = ", ".join("!" + a.__name__ for a in args if hasattr(a, "__name__"))
            raise ValueError(f"{key}: unknown choice {tag} (one of {names})")
        return
    if dataclasses.is_dataclass(schema):
        if data is None:
            return
        if not isinstance(data, dict):
            raise ValueError(f"{key}: expected a mapping of {schema.__name__} settings, got "
                             f"{_describe(data)}")
        hints = typing.get_type_hints(schema)
        names = [f.name for f in dataclasses.fields(schema)]
        for name, value in data.items():
            path = f"{where}.{name}" if where else str(name)
            if name not in hints or name not in names:
                raise ValueError(f"unknown key {path!r} for {schema.__name__} (misspelt?); "
                                 f"known keys: {', '.join(names)}")
            check_tree(value, hints[name], path)
        return
    if schema in (int, float):
        numeric = isinstance(data, (int, float)) and not isinstance(data, bool)
        if not numeric or (schema is int and isinstance(data, float)):
            raise ValueError(f"{key}: expected {'an integer' if schema is int else 'a number'}, "
                             f"got {_describe(data)}")
    elif schema is bool and not isinstance(data, bool):
        raise ValueError(f"{key}: expected true or false, got {_describe(data)}")
    elif schema is str and not isinstance(data, str):
        raise ValueError(f"{key}: expected a string, got {_describe(data)}")
    elif origin is list:
        if not isinstance(data, list):
            raise ValueError(f"{key}: expected a list, got {_describe(data)}")
        for i, item in enumerate(data):
            check_tree(item, args[0] if args else typing.Any, f"{key}[{i}]")


def load_scenario(schema: type[T], path: str | Path | None = None, text: str | None = None) -> T:
    """Load ``path`` (or YAML ``text``) into the dataclass ``schema``.

    Keys missing from the YAML keep the schema's defaults (an empty or
    comment-only file is the defaults); a key that the schema does not know is
    an error naming the key and the file (a misspelt key never silently becomes
    a default).
    """
    if (path is None) == (text is None):
        raise TypeError("give exactly one of path or text")
    source = str(path) if path is not None else "<scenario text>"
    if path is not None:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except OSError as e:
            raise ScenarioError(f"{source}: cannot read scenario file: {e.strerror}") from None
        except UnicodeDecodeError as e:
            raise ScenarioError(f"{source}: not UTF-8 text (byte {e.start}: "
                                f"{e.object[e.start:e.start + 1]!r})") from None
    try:  # a clear syntax error before Drake's typed loader sees the text
        data = yaml.load(text, Loader=_TagTolerantLoader)
    except yaml.YAMLError as e:
        raise ScenarioError(f"{source}: malformed YAML: {e}".replace("\n", " ")) from None
    if data is None:  # empty or comments only: every default
        data, text = {}, "{}"
    try:
        check_tree(data, resolve_annotations(schema))
    except ValueError as e:
        raise ScenarioError(f"{source}: {e}") from None
    try:
        return yaml_load_typed(schema=schema, data=text or "{}")
    except (RuntimeError, ValueError, TypeError, AssertionError) as e:
        message = str(e)
        m = re.search(r"fields \[(.*)\] were unknown", message)
        if m:
            message = f"unknown key(s) {m.group(1)} for {schema.__name__} (misspelt?)"
        raise ScenarioError(f"{source}: {message}") from None


def dump_scenario(scenario) -> str:
    """The scenario as YAML text that :func:`load_scenario` reads back."""
    assert dataclasses.is_dataclass(scenario)
    return yaml_dump_typed(scenario, schema=resolve_annotations(type(scenario)))
