"""The studies' figures: matplotlib's setup, the saved file and the mark of the default, in one
place (each study draws its own axes)."""

from contextlib import contextmanager
from pathlib import Path


@contextmanager
def figure(path, columns: int = 1, size=(5.5, 3.8)):
    """``with figure("docs/img/x.png", 2) as (fig, axes):`` draw; the file is written on exit."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, columns, figsize=size)
    yield fig, axes
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    print(f"wrote {path}")


def mark_default(ax, x: float, label: str) -> None:
    """A dashed vertical line at the default's x, labelled along it."""
    ax.axvline(x, color="gray", ls="--", lw=0.8)
    ax.text(x * 1.04, 0.3, label, rotation=90, fontsize=8, color="gray", transform=ax.get_xaxis_transform())
