"""Data files shipped with intentsim, and the few lines that locate them."""

from importlib import resources
from pathlib import Path


def model_path(name: str) -> Path:
    """Absolute path of a file shipped in ``intentsim.models``.

    Raises FileNotFoundError naming the file and what is available.
    """
    root = resources.files(__name__)
    path = Path(str(root.joinpath(name)))
    if not path.is_file():
        available = sorted(p.name for p in Path(str(root)).iterdir() if p.is_file()
                           and not p.name.startswith(("_", ".")))
        raise FileNotFoundError(f"no model file {name!r} in intentsim.models; have: {available}")
    return path


def read_text(name: str) -> str:
    """Text of a file shipped in ``intentsim.models``."""
    return model_path(name).read_text()
