"""Oracle of :meth:`usblkit.mission.policies.StationKeeper.optimum` (tests only).

The optimum as it was computed before its Nelder-Mead searches ran side by side: the same
grid search, then one ``scipy.optimize.minimize(method="Nelder-Mead")`` per start, with a
scalar objective call per simplex move. ``tests/test_guidance.py`` compares the library's
batched searches with it.
"""

from __future__ import annotations

import numpy as np
from scipy import optimize

from usblkit._types import FloatArray
from usblkit.mission.policies import StationKeeper


def scipy_optimum(
    keeper: StationKeeper, shape: FloatArray, depth: FloatArray
) -> tuple[FloatArray, int]:
    """u* (2,) [m] and the number of scalar objective calls of the Nelder-Mead searches."""
    half = float(np.max(np.hypot(*shape.T)) + np.max(depth))
    g = np.linspace(-half, half, keeper.grid_points)
    grid = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    ld = keeper.log_det(grid, shape, depth)
    best, best_ld = grid[int(np.argmax(ld))], float(np.max(ld))
    calls = 0
    if np.isfinite(best_ld):
        for i in np.argsort(ld)[::-1][: keeper.starts]:
            res = optimize.minimize(
                lambda v: -float(keeper.log_det(v, shape, depth)),
                grid[i],
                method="Nelder-Mead",
                options={"xatol": 0.01, "fatol": 1e-12, "maxiter": 4000},
            )
            calls += int(res.nfev)
            if -res.fun > best_ld:
                best, best_ld = res.x, -float(res.fun)
    return np.array(best, dtype=float), calls
