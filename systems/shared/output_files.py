"""Writing the files a user asked for, as the path means it: one function for every output.

A result replaces an old file only whole: it is written to a temporary in the
target's own folder (unique per writer: ``tempfile``, so two writers of one
name never share a temporary) and renamed over the target. But a path is not
always a plain file:

* a **symlink** is written *through*: the file it points at is replaced, the
  link stays (as ``open(path, "w")`` and the shell's ``>`` do);
* a **device, FIFO or socket** (``/dev/null``, ``/dev/stdout``, a named pipe)
  is written straight, never renamed over: replacing ``/dev/full`` by a regular
  file (as root may) would break the machine for everyone.

Every failure is an :class:`OutputFileError` (an ``OSError``) whose message
names the file, and nothing half-written is left behind. A new file gets the
mode ``open`` would give it (0o666 minus the umask); a replaced file keeps its
mode.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

import numpy as np


class OutputFileError(OSError):
    """An output that could not be written; ``str()`` names the file and the reason."""

    def __str__(self) -> str:
        return f"{self.filename}: cannot write ({self.strerror})"


def default_file_mode() -> int:
    """What ``open(path, "w")`` would give a new file: 0o666 minus the umask."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _failed(path: Path, error: OSError) -> OutputFileError:
    return OutputFileError(error.errno, error.strerror or str(error), str(path))


@contextlib.contextmanager
def open_output(path: str | Path, mode: str = "w", **open_kwargs) -> Iterator[IO]:
    """A file object for ``path`` (``mode`` "w" or "wb"); on a clean exit it becomes
    ``path`` (see the module docstring); on an exception nothing of it remains."""
    if mode not in ("w", "wb"):
        raise ValueError(f"open_output: mode must be 'w' or 'wb', got {mode!r}")
    path = Path(path)
    target = Path(os.path.realpath(path))  # through every symlink
    try:
        existing = os.stat(target)
    except FileNotFoundError:
        existing = None
    except OSError as e:
        raise _failed(path, e) from None
    if existing is not None and not stat.S_ISREG(existing.st_mode):
        if stat.S_ISDIR(existing.st_mode):
            raise OutputFileError(21, "is a directory", str(path))
        try:  # a device or a pipe: written straight
            with open(target, mode, **open_kwargs) as f:
                yield f
        except OSError as e:
            raise _failed(path, e) from None
        return
    try:
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.",
                                   suffix=".partial")
    except OSError as e:
        raise _failed(path, e) from None
    try:
        with os.fdopen(fd, mode, **open_kwargs) as f:
            yield f
        # mkstemp makes 0600; an output is for whoever could read the file it replaces
        os.chmod(tmp, stat.S_IMODE(existing.st_mode) if existing else default_file_mode())
        os.replace(tmp, target)
    except OSError as e:
        Path(tmp).unlink(missing_ok=True)
        raise _failed(path, e) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` as :func:`open_output` does. Returns ``path``."""
    with open_output(path, "w", encoding="utf-8") as f:
        f.write(text)
    return Path(path)


def write_npz(path: str | Path, arrays: dict) -> Path:
    """Write ``arrays`` as a compressed ``.npz`` at exactly ``path`` (numpy would add a
    suffix to a name without one). Returns ``path``."""
    with open_output(path, "wb") as f:
        np.savez_compressed(f, **arrays)
    return Path(path)
