r"""Streaming error statistics of the Monte Carlo: named power sums and the moments from them.

Each (block, point) cell contributes power sums of the error e = estimate - truth, i.e. moments
shifted by the true value: count, sum e, sum e e^T, sum ‖e‖² e, sum ‖e‖⁴ (:class:`PowerSums`).
Sums merge by addition in a fixed order (bitwise reproducible), which a Welford update would
not make any more exact: what makes naive power sums fragile is a mean far from zero, and the
shift by the truth leaves a mean (the bias) far below the spread, so the central moments lose
no significant digits. :func:`error_moments` turns a point's sums into its bias, covariance and
fourth central moment.

Point error and its standard error
----------------------------------
For one estimate with errors e_i (i = 1..n), mean
:math:`\bar e` and :math:`d_i = |e_i - \bar e|^2`,
:math:`\hat\epsilon_p^2 = \sum_i d_i/(n - 1)` (the sum of the two sample variances) and,
to leading order in 1/n,

.. math:: \operatorname{Var}\hat\epsilon_p^2 \approx \frac{\mu_4 - \epsilon_p^4}{n},
          \quad \mu_4 = E|e - \mu|^4,

estimated with the sample :math:`\mu_4` and :math:`\epsilon_p^2`. For Gaussian errors with
covariance eigenvalues :math:`\lambda_{1,2}` this is
:math:`2(\lambda_1^2 + \lambda_2^2)/n`: a relative error between :math:`\sqrt{1/n}`
(isotropic) and :math:`\sqrt{2/n}` (one dominant axis), so SPEC's :math:`\sqrt{2/n}` is the
upper end. For E > 1 estimates (independent AUVs) the variances add:
:math:`\operatorname{SE}^2 = \sum_e \operatorname{Var}_e / E^2`. The ratio's SE is
SE / bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usblkit._types import FloatArray
from usblkit.montecarlo.estimators import Estimates

__all__ = ["FIELDS", "ErrorMoments", "PowerSums", "cell_sums", "error_moments"]

#: The power sums, in the order of the leading axis of :attr:`PowerSums.data`.
FIELDS = ("count", "sum_x", "sum_y", "sum_xx", "sum_xy", "sum_yy", "sum_rx", "sum_ry", "sum_rr")


@dataclass(frozen=True)
class PowerSums:
    """Power sums of the errors (e_x, e_y), r = e_x² + e_y², one per field of :data:`FIELDS`.

    ``data`` holds them stacked on its leading axis, shape (9, ...): one addition merges all
    nine, in a fixed order.
    """

    data: FloatArray

    @property
    def count(self) -> FloatArray:
        """Number of valid samples."""
        return self.data[0]

    @property
    def sum_x(self) -> FloatArray:
        """sum e_x [m]."""
        return self.data[1]

    @property
    def sum_y(self) -> FloatArray:
        """sum e_y [m]."""
        return self.data[2]

    @property
    def sum_xx(self) -> FloatArray:
        """sum e_x² [m²]."""
        return self.data[3]

    @property
    def sum_xy(self) -> FloatArray:
        """sum e_x e_y [m²]."""
        return self.data[4]

    @property
    def sum_yy(self) -> FloatArray:
        """sum e_y² [m²]."""
        return self.data[5]

    @property
    def sum_rx(self) -> FloatArray:
        """sum r e_x [m³]."""
        return self.data[6]

    @property
    def sum_ry(self) -> FloatArray:
        """sum r e_y [m³]."""
        return self.data[7]

    @property
    def sum_rr(self) -> FloatArray:
        """sum r² [m⁴]."""
        return self.data[8]

    @staticmethod
    def merge_cells(cells: list[PowerSums], cell_point: np.ndarray, n_points: int) -> PowerSums:
        """Sum cells (9, E, c) in order into points; ``cell_point`` maps cell -> point.

        Cells must be point-major (each point's cells consecutive). Returns (9, P, E).
        """
        stacked = np.concatenate([c.data for c in cells], axis=-1)  # (9, E, n_cells)
        starts = np.searchsorted(cell_point, np.arange(n_points)).astype(np.intp)
        if stacked.shape[-1] != n_points:
            stacked = np.add.reduceat(stacked, starts, axis=-1)
        return PowerSums(np.moveaxis(stacked, 2, 1))


def cell_sums(est: Estimates) -> PowerSums:
    """Power sums (9, E, k) of a block's errors (E, k, s) over its samples (valid ones only)."""
    ex, ey, valid = est.x, est.y, est.valid
    Q = np.empty((len(FIELDS), *ex.shape))
    Q[1], Q[2] = ex, ey
    if valid is not None:
        Q[0] = valid
        Q[1][~valid] = 0.0
        Q[2][~valid] = 0.0
    ex, ey = Q[1], Q[2]
    np.multiply(ex, ex, out=Q[3])
    np.multiply(ex, ey, out=Q[4])
    np.multiply(ey, ey, out=Q[5])
    r = Q[8]
    np.add(Q[3], Q[5], out=r)
    np.multiply(r, ex, out=Q[6])
    np.multiply(r, ey, out=Q[7])
    r *= r
    if valid is not None:
        return PowerSums(Q.sum(axis=-1))
    out = np.empty(Q.shape[:-1])
    out[0] = Q.shape[-1]  # every sample counts
    out[1:] = Q[1:].sum(axis=-1)
    return PowerSums(out)


@dataclass(frozen=True)
class ErrorMoments:
    """Moments of the error of each estimate, from its power sums (shape (P, E) each)."""

    n_valid: np.ndarray  #: samples in the statistics (int)
    bias: FloatArray  #: (P, E, 2) mean error [m]
    covariance: FloatArray  #: (P, E, 2, 2) sample covariance, ddof = 1 [m²]
    fourth_central_moment: FloatArray  #: mu_4 = E|e - mean|⁴ [m⁴]
    point_error_variance: FloatArray  #: Var of the estimate of eps_p², (mu_4 - eps_p⁴)/n [m⁴]


def error_moments(sums: PowerSums) -> ErrorMoments:
    r"""Bias, covariance and :math:`\mu_4` of the errors from their power sums.

    With :math:`\bar e` the mean, :math:`w = |\bar e|^2`, :math:`R = \overline{|e|^2}`:

    .. math:: \mu_4 = \overline{r^2} - 4\,\bar e\cdot\overline{r e} + 2 w R
              + 4\,\bar e^T\,\overline{e e^T}\,\bar e - 3 w^2

    (the binomial expansion of :math:`E|e - \bar e|^4`). Statistics need two samples; with
    fewer they are NaN.
    """
    cnt = sums.count
    nn = np.where(cnt > 1, cnt, np.nan)
    mx, my = sums.sum_x / nn, sums.sum_y / nn
    cxx = sums.sum_xx / nn - mx * mx  # biased (1/n) central moments
    cxy = sums.sum_xy / nn - mx * my
    cyy = sums.sum_yy / nn - my * my
    w = mx * mx + my * my
    R = (sums.sum_xx + sums.sum_yy) / nn
    mu4 = (
        sums.sum_rr / nn
        - 4.0 * (mx * sums.sum_rx + my * sums.sum_ry) / nn
        + 2.0 * w * R
        + 4.0 * (mx * mx * sums.sum_xx + 2 * mx * my * sums.sum_xy + my * my * sums.sum_yy) / nn
        - 3.0 * w * w
    )
    tr_biased = cxx + cyy
    corr = nn / (nn - 1.0)
    cov = np.empty((*cxx.shape, 2, 2))
    cov[..., 0, 0], cov[..., 0, 1] = cxx * corr, cxy * corr
    cov[..., 1, 0], cov[..., 1, 1] = cxy * corr, cyy * corr
    return ErrorMoments(
        n_valid=np.rint(cnt).astype(np.int64),
        bias=np.stack([mx, my], axis=-1),
        covariance=cov,
        fourth_central_moment=mu4,
        point_error_variance=np.maximum(mu4 - tr_biased**2, 0.0) / nn,
    )
