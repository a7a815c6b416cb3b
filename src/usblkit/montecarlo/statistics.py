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

__all__ = ["FIELDS", "ErrorMoments", "PowerSums", "error_moments", "field_names"]


def field_names(dims: int) -> tuple[str, ...]:
    """Names of the power sums of D-component errors, in the order of :attr:`PowerSums.data`.

    count, sum e_i (i < D), sum e_i e_j (i <= j, row by row), sum r e_i, sum r² (r = ‖e‖²);
    for D = 2: :data:`FIELDS`.
    """
    axes = "xyz"[:dims]
    pairs = [a + b for i, a in enumerate(axes) for b in axes[i:]]
    return (
        "count",
        *(f"sum_{a}" for a in axes),
        *(f"sum_{p}" for p in pairs),
        *(f"sum_r{a}" for a in axes),
        "sum_rr",
    )


#: The power sums of horizontal errors (D = 2), in the order of :attr:`PowerSums.data`.
FIELDS = field_names(2)


@dataclass(frozen=True)
class PowerSums:
    """Power sums of the errors e (D components), r = ‖e‖², one per field of
    :func:`field_names` (for D = 2: :data:`FIELDS`).

    ``data`` holds them stacked on its leading axis, shape (F, ...): one addition merges all
    of them, in a fixed order.
    """

    data: FloatArray

    @property
    def dims(self) -> int:
        """D, the components of the errors (F = 2 + 2D + D(D+1)/2 fields)."""
        F = self.data.shape[0]
        for d in (1, 2, 3):
            if 2 + 2 * d + d * (d + 1) // 2 == F:
                return d
        raise ValueError(f"power sums must have 5, 9 or 14 fields; got {F}")

    def field(self, name: str) -> FloatArray:
        """One power sum by name (``"count"``, ``"sum_x"``, ``"sum_xy"``, ``"sum_rr"``, ...)."""
        return self.data[field_names(self.dims).index(name)]

    @property
    def count(self) -> FloatArray:
        """Number of valid samples."""
        return self.data[0]

    @staticmethod
    def merge_cells(cells: list[PowerSums], cell_point: np.ndarray, n_points: int) -> PowerSums:
        """Sum cells (F, E, c) in order into points; ``cell_point`` maps cell -> point.

        Cells must be point-major (each point's cells consecutive). Returns (F, P, E).
        """
        stacked = np.concatenate([c.data for c in cells], axis=-1)  # (F, E, n_cells)
        starts = np.searchsorted(cell_point, np.arange(n_points)).astype(np.intp)
        if stacked.shape[-1] != n_points:
            stacked = np.add.reduceat(stacked, starts, axis=-1)
        return PowerSums(np.moveaxis(stacked, 2, 1))


@dataclass(frozen=True)
class ErrorMoments:
    """Moments of the error of each estimate, from its power sums (shape (P, E) each)."""

    n_valid: np.ndarray  #: samples in the statistics (int)
    bias: FloatArray  #: (P, E, D) mean error [m]
    covariance: FloatArray  #: (P, E, D, D) sample covariance, ddof = 1 [m²]
    fourth_central_moment: FloatArray  #: mu_4 = E|e - mean|⁴ [m⁴]
    point_error_variance: FloatArray  #: Var of the estimate of eps_p², (mu_4 - eps_p⁴)/n [m⁴]


def error_moments(sums: PowerSums) -> ErrorMoments:
    r"""Bias, covariance and :math:`\mu_4` of the errors from their power sums.

    With :math:`\bar e` the mean, :math:`w = |\bar e|^2`, :math:`R = \overline{|e|^2}`:

    .. math:: \mu_4 = \overline{r^2} - 4\,\bar e\cdot\overline{r e} + 2 w R
              + 4\,\bar e^T\,\overline{e e^T}\,\bar e - 3 w^2

    (the binomial expansion of :math:`E|e - \bar e|^4`), summed over the components in their
    order. Statistics need two samples; with fewer they are NaN.
    """
    D = sums.dims
    names = field_names(D)
    f = dict(zip(names, sums.data, strict=True))
    axes = "xyz"[:D]
    pairs = [(i, j) for i in range(D) for j in range(i, D)]
    cnt = sums.count
    nn = np.where(cnt > 1, cnt, np.nan)
    mean = [f[f"sum_{a}"] / nn for a in axes]
    s2 = {(i, j): f[f"sum_{axes[i]}{axes[j]}"] for i, j in pairs}
    c = {(i, j): s2[i, j] / nn - mean[i] * mean[j] for i, j in pairs}  # biased (1/n) moments
    w = mean[0] * mean[0]
    R = s2[0, 0]
    t3 = mean[0] * f["sum_rx"]
    tr_biased = c[0, 0]
    for i in range(1, D):
        w = w + mean[i] * mean[i]
        R = R + s2[i, i]
        t3 = t3 + mean[i] * f[f"sum_r{axes[i]}"]
        tr_biased = tr_biased + c[i, i]
    R = R / nn
    quad = mean[0] * mean[0] * s2[0, 0]
    for i, j in pairs[1:]:
        quad = quad + (mean[i] * mean[i] * s2[i, j] if i == j else 2 * mean[i] * mean[j] * s2[i, j])
    mu4 = f["sum_rr"] / nn - 4.0 * t3 / nn + 2.0 * w * R + 4.0 * quad / nn - 3.0 * w * w
    corr = nn / (nn - 1.0)
    cov = np.empty((*cnt.shape, D, D))
    for i, j in pairs:
        cov[..., i, j] = c[i, j] * corr
        cov[..., j, i] = c[i, j] * corr
    return ErrorMoments(
        n_valid=np.rint(cnt).astype(np.int64),
        bias=np.stack(mean, axis=-1),
        covariance=cov,
        fourth_central_moment=mu4,
        point_error_variance=np.maximum(mu4 - tr_biased**2, 0.0) / nn,
    )
