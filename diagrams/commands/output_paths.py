"""Checks on output paths that commands run before their work, not after it."""

from __future__ import annotations

import os
from pathlib import Path


def add_unchecked_argument(parser) -> None:
    """``--unchecked``: past the plausibility checks on recordings, for data a user means."""
    parser.add_argument("--unchecked", action="store_true",
                        help="skip the plausibility checks on the recordings (clock, units, "
                             "scene fit) for data that really is so")


def check_output_file(path: Path | None, flag: str, suffix: str | None = None) -> None:
    """A file ``flag`` may write: no folder, its folder exists (or can be made) and can be
    written to; ``suffix``: its name ends so (``.npz`` for datasets and models). A device or
    pipe (``/dev/null``) is written straight, so only it must be writable."""
    if path is None:
        return
    if suffix is not None and path.suffix != suffix:
        raise ValueError(f"{flag} {path}: must be a {suffix} file (its name ends in {suffix})")
    if path.is_dir():
        raise ValueError(f"{flag} {path}: is a directory")
    if path.exists() and not path.resolve().is_file():
        if not os.access(path, os.W_OK):
            raise ValueError(f"{flag} {path}: cannot be written to")
        return
    parent = path.resolve().parent
    while not parent.exists():  # the nearest existing ancestor must be a writable folder
        parent = parent.parent
    _check_writable_folder(parent, f"{flag} {path}")


def _check_writable_folder(folder: Path, what: str) -> None:
    if not folder.is_dir():
        raise ValueError(f"{what}: {folder} is not a directory")
    # os.access sees a read-only file system even as root (who may write anywhere else)
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ValueError(f"{what}: the folder {folder} is read-only")


def make_parent(path: Path) -> Path:
    """``path``, its folder made (the one :func:`check_output_file` allowed)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def check_output_dir(path: Path | None, flag: str) -> None:
    """A folder ``flag`` may fill: it does not exist yet, or it is a folder."""
    if path is None:
        return
    if path.exists() and not path.is_dir():
        raise ValueError(f"{flag} {path}: exists and is not a directory")
    folder = path
    while not folder.exists():
        folder = folder.parent
    _check_writable_folder(folder, f"{flag} {path}")
