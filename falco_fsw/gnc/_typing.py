"""Type aliases for the annotations of falco_fsw.gnc.

The gnc modules import these under ``typing.TYPE_CHECKING`` only (their annotations
are strings: ``from __future__ import annotations``), so this module, and
numpy.typing with it, is never imported at run time: no start-up cost, no change to
the hot path.
"""
from __future__ import annotations

from typing import Sequence, TypeAlias

import numpy as np
from numpy.typing import NDArray

__all__ = ["FloatArray", "IntArray", "Vector", "Matrix"]

FloatArray: TypeAlias = NDArray[np.float64]
IntArray: TypeAlias = NDArray[np.int32]
# What a function reads element by element (float(v[0]), len(v)): a sequence of
# numbers or a 1-D float array.
Vector: TypeAlias = Sequence[float] | FloatArray
# Nested lists of floats, the simplex's and the small inverses' matrices.
Matrix: TypeAlias = list[list[float]]
