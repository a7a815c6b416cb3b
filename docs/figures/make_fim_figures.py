"""Recreate Figs. 3 and 5 of the paper: writes docs/figures/fig3_formations.png, fig5_fim_maps.png.

Run: ``.venv/bin/python docs/figures/make_fim_figures.py``. The figures are the report's own
(:func:`usblkit.reproduce.stage_fig3`, :func:`usblkit.reproduce.stage_fig5` on the ``paper``
scenario at full resolution), so the docs and ``usblkit reproduce`` never disagree.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

from usblkit.reproduce import Context, stage_fig3, stage_fig5  # noqa: E402
from usblkit.scenario import load_scenario  # noqa: E402

HERE = Path(__file__).resolve().parent


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        ctx = Context(load_scenario("paper"), Path(tmp), seed=0, quick=False)
        for stage in (stage_fig3, stage_fig5):
            for entry in stage(ctx).figures:
                shutil.copyfile(Path(tmp) / entry.files[0], HERE / entry.files[0])
                print(HERE / entry.files[0])  # noqa: T201 - a script reports what it wrote


if __name__ == "__main__":
    main()
