"""Array type aliases shared by every numerical module."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
"""A float64 array (vector or matrix); units and frame are given where it is used."""

BoolArray = npt.NDArray[np.bool_]
"""A boolean array (masks, occupancy grids)."""

IntArray = npt.NDArray[np.int64]
"""An int64 array (indices, cells)."""

IndexArray = npt.NDArray[np.intp]
"""An array of native indices (fancy indexing into MuJoCo's arrays)."""

Int8Array = npt.NDArray[np.int8]
"""An int8 array (small codes, e.g. the active-set modes −1/0/+1)."""
