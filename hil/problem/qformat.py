"""Fixed-point formats shared with the firmware (see firmware/docs/formats.md).

Q16.16 (``fx``) holds positions, gains and parameters; Q2.30 holds values in
[0, 1].  Conversions round to nearest and saturate like the firmware does.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FX_ONE = 1 << 16
FX30_ONE = 1 << 30
INT32_MIN = -(1 << 31)
INT32_MAX = (1 << 31) - 1


def to_fx(x: float) -> int:
    """Nearest Q16.16 integer to ``x``, saturated to int32."""
    v = int(np.round(x * FX_ONE))
    return max(INT32_MIN, min(INT32_MAX, v))


def from_fx(v: int) -> float:
    """The real value of a Q16.16 integer."""
    return v / FX_ONE


def to_fx_array(x: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """Element-wise :func:`to_fx`."""
    a = np.round(np.asarray(x, dtype=np.float64) * FX_ONE)
    return np.clip(a, INT32_MIN, INT32_MAX).astype(np.int64)


def quantise(x: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Values as the firmware sees them after conversion to Q16.16."""
    return to_fx_array(x).astype(np.float64) / FX_ONE
