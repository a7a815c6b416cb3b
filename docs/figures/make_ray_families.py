"""The ray families of usblkit.ocean.eigenrays in two waters (docs/ocean.md).

Run as ``.venv/bin/python docs/figures/make_ray_families.py``; writes
``docs/figures/ray_families.png``: an SBE 9-like surface duct (array at 5 m, AUV at 40 m at
3305 m, where the direct ray is in shadow) and a steep gradient below a near-isovelocity layer
(a turned ray first, 1.9 ms before the direct one).
"""

from __future__ import annotations

from pathlib import Path

from usblkit.figures._common import save_figure
from usblkit.figures.profile import plot_eigenrays
from usblkit.ocean import SoundSpeedProfile

OUT = Path(__file__).resolve().parent / "ray_families.png"
DUCT = SoundSpeedProfile(
    depth=[0.0, 55.0, 60.0, 100.0, 300.0, 1000.0],
    speed=[1541.34, 1542.24, 1538.0, 1533.0, 1510.0, 1482.0],
)
STEEP = SoundSpeedProfile(depth=[2.0, 100.0, 130.0, 1000.0], speed=[1500.0, 1500.2, 1540.0, 1541.0])


def main() -> None:
    fig = plot_eigenrays(
        [
            ("surface duct: array 5 m, AUV 40 m, 3305 m away (no direct ray beyond 2568 m)",
             DUCT, 5.0, 40.0, 3305.0, 70.0),
            ("steep gradient under a near-isovelocity layer: array 10 m, AUV 60 m, 1560 m away",
             STEEP, 10.0, 60.0, 1560.0, 160.0),
        ]
    )  # fmt: skip
    save_figure(fig, OUT)
    print(OUT)  # noqa: T201 - a script reports what it wrote


if __name__ == "__main__":
    main()
