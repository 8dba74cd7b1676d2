"""Writing matplotlib figures for the evaluation commands (headless: the Agg backend).

matplotlib is imported when a figure is first asked for, not with the
evaluation modules: runs without ``--figures`` never pay for it.
"""

from pathlib import Path

from intentsim.systems.shared.output_files import open_output


def pyplot():
    """``matplotlib.pyplot`` on the non-interactive Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: Path, dpi: int = 120) -> Path:
    """Lay out ``fig``, write it to ``path`` and free it; returns ``path``."""
    fig.tight_layout()
    with open_output(path, "wb") as f:
        fig.savefig(f, dpi=dpi, format=Path(path).suffix.lstrip(".") or "png")
    pyplot().close(fig)
    return path
