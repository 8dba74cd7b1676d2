"""Checks on output paths that commands run before their work, not after it."""

from __future__ import annotations

from pathlib import Path


def check_output_file(path: Path | None, flag: str) -> None:
    """A file ``flag`` may write: its folder exists (or can be made) and it is no folder."""
    if path is None:
        return
    if path.is_dir():
        raise ValueError(f"{flag} {path}: is a directory")
    parent = path.parent
    while not parent.exists():  # the nearest existing ancestor must be a folder
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"{flag} {path}: {parent} is not a directory")


def make_parent(path: Path) -> Path:
    """``path``, its folder made (the one :func:`check_output_file` allowed)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def check_output_dir(path: Path | None, flag: str) -> None:
    """A folder ``flag`` may fill: it does not exist yet, or it is a folder."""
    if path is not None and path.exists() and not path.is_dir():
        raise ValueError(f"{flag} {path}: exists and is not a directory")
