"""Type aliases shared by the numeric modules."""

from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
ArrayLike = npt.ArrayLike
FloatOrArray = float | FloatArray
Any_ = Any

__all__ = ["ArrayLike", "FloatArray", "FloatOrArray"]
