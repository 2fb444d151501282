"""Figures of a notebook run as a plain script (``python notebooks/02_one_trial_by_hand.py``).

In Jupyter a figure appears under its cell; run as a script there is no cell to show it in, and
``plt.show()`` on a headless machine draws nothing. :func:`figures_to_files` makes the script
save instead: every ``plt.show()`` writes each open pyplot figure, and every ``display`` of a
``matplotlib.figure.Figure`` writes that figure, to ``figure_NN.png`` in the folder it names
(printing the path); anything else goes to IPython's ``display`` as before. Inside a Jupyter
kernel it changes nothing.
"""

from __future__ import annotations

import sys
from pathlib import Path


def figures_to_files(script: str | None, display):
    """The ``display`` the notebook should use; as a script, figures go to
    ``<repository>/runs/notebooks/<script's stem>/`` (``script``: the notebook's ``__file__``)."""
    if "ipykernel" in sys.modules or not script:
        return display
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    folder = Path(script).resolve().parents[1] / "runs" / "notebooks" / Path(script).stem
    saved: list[Path] = []
    print(f"run as a script: the figures go to {folder}/")

    def save(fig: Figure) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        saved.append(folder / f"figure_{len(saved) + 1:02d}.png")
        fig.savefig(saved[-1], dpi=110)
        print(f"figure saved: {saved[-1]}")

    def show(*args, **kwargs) -> None:
        for number in plt.get_fignums():
            save(plt.figure(number))
            plt.close(number)

    def to_file_or_display(*objects, **kwargs) -> None:
        for obj in objects:
            if isinstance(obj, Figure):
                save(obj)
            else:
                display(obj, **kwargs)

    plt.show = show
    return to_file_or_display
