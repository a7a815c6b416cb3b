"""Type aliases shared by the numeric modules."""

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
ArrayLike = npt.ArrayLike
FloatOrArray = float | FloatArray

__all__ = ["ArrayLike", "FloatArray", "FloatOrArray"]
