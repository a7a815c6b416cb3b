"""Benchmark: detection range r_c for 1000 frequencies, Lambert-W closed form vs a brentq loop."""

from __future__ import annotations

import timeit

import numpy as np
from scipy.optimize import brentq

from _report import status, write_section
from usblkit import acoustics

KW = {
    "source_level": 190.0,
    "target_strength": 3.0,
    "n_transducers": 5,
    "detection_threshold": 10.0,
    "wind_speed": 0.2,
    "shipping": 0.5,
}


def brentq_loop(freqs: np.ndarray) -> np.ndarray:
    out = np.empty_like(freqs)
    for i, f in enumerate(freqs):
        out[i] = brentq(
            lambda l, f=f: float(
                acoustics.echo_margin(l, link=acoustics.LinkBudget(frequency=f, **KW))
            ),
            1e-6,
            1e7,
            xtol=1e-9,
            rtol=1e-13,
        )
    return out


def main() -> None:
    freqs = np.linspace(1e3, 100e3, 1000)
    closed = acoustics.detection_range(link=acoustics.LinkBudget(frequency=freqs, **KW))
    ref = brentq_loop(freqs)
    err = float(np.max(np.abs(closed / ref - 1)))
    t_closed = (
        min(
            timeit.repeat(
                lambda: acoustics.detection_range(link=acoustics.LinkBudget(frequency=freqs, **KW)),
                number=20,
                repeat=5,
            )
        )
        / 20
    )
    t_loop = min(timeit.repeat(lambda: brentq_loop(freqs), number=1, repeat=3))
    md = f"""## Link budget: detection range r_c

r_c for 1000 frequencies (1-100 kHz, SL = 190 dB), one run:

| method | time for 1000 | per frequency |
|---|---:|---:|
| Lambert-W closed form, vectorized | {t_closed * 1e3:.3f} ms | {t_closed * 1e6:.0f} ns |
| `brentq` loop on `echo_margin` | {t_loop * 1e3:.1f} ms | {t_loop * 1e3:.0f} µs |

Speed-up **{t_loop / t_closed:.0f}×**; largest relative difference between the two:
{err:.1e}."""
    status(
        "acoustics",
        "r_c: Lambert-W closed form / `brentq` loop",
        f"{t_loop / t_closed:.0f}× faster",
    )
    write_section("acoustics", md)


if __name__ == "__main__":
    main()
