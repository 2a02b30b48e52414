"""3x3 inverse on plain floats, for the hot path (the simplex's warm start, the EKF).

For matrices this small a cofactor inverse on Python floats costs less than one numpy
call. Shared by simplex.py and estimator.py.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

if TYPE_CHECKING:
    from falco_fsw.gnc._typing import Matrix

__all__ = ["inv3"]


def inv3(m: Sequence[Sequence[float]], rel_tol: float = 0.0) -> Matrix | None:
    """Inverse of the 3x3 matrix m (nested lists or tuples) as nested lists.

    Returns None when |det| <= rel_tol · max|m_ij|³ (singular for this purpose); with
    rel_tol = 0 only an exactly singular matrix is refused.
    """
    (a, b, c), (d, e, f), (g, h, k) = m
    A0, B0, C0 = e * k - f * h, f * g - d * k, d * h - e * g
    det = a * A0 + b * B0 + c * C0
    if rel_tol > 0.0:
        scale = max(abs(a), abs(b), abs(c), abs(d), abs(e), abs(f), abs(g), abs(h), abs(k))
        if abs(det) <= rel_tol * scale * scale * scale:
            return None
    elif det == 0.0:
        return None
    inv = 1.0 / det
    return [[A0 * inv, (c * h - b * k) * inv, (b * f - c * e) * inv],
            [B0 * inv, (a * k - c * g) * inv, (c * d - a * f) * inv],
            [C0 * inv, (b * g - a * h) * inv, (a * e - b * d) * inv]]
