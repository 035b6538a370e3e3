"""The array types passed between steps: the dtype in the type, the shape in each docstring."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

F64Array = NDArray[np.float64]
F32Array = NDArray[np.float32]
FloatArray = NDArray[np.floating[Any]]
"""float32 or float64."""
IntArray = NDArray[np.integer[Any]]
"""Any integer width (labels, indices, counts)."""
I64Array = NDArray[np.int64]
I32Array = NDArray[np.int32]
BoolArray = NDArray[np.bool_]
I8Array = NDArray[np.int8]
"""Small labels (a point's segment)."""
