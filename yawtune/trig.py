"""sin, cos and atan2 as plain polynomial arithmetic (after Cephes, S. L. Moshier).

Why not libm: the filter's sensor stage needs four sines/cosines and one atan2 per
sample. As calls into libm they cost most of its time and cannot be vectorised; as
polynomials LLVM vectorises the loop, and — since only IEEE additions, multiplications
and divisions are used, with no fused or reordered operations — every sample's result
is the same whether it is computed in a vector lane or alone, in one pass or in
chunks, and on every machine. Accuracy is within a few units in the last place of the
libm results (tests/test_trig.py measures it).
"""

from __future__ import annotations

import math

from numba import njit

# π/4 split in three parts for an exact range reduction (Cephes DP1..DP3)
_DP1 = 7.85398125648498535156e-1
_DP2 = 3.77489470793079817668e-8
_DP3 = 2.69515142907905952645e-15
_FOPI = 1.27323954473516268615  # 4/π

_S0 = 1.58962301576546568060e-10
_S1 = -2.50507477628578072866e-8
_S2 = 2.75573136213857245213e-6
_S3 = -1.98412698295895385996e-4
_S4 = 8.33333333332211858878e-3
_S5 = -1.66666666666666307295e-1

_C0 = -1.13585365213876817300e-11
_C1 = 2.08757008419747316778e-9
_C2 = -2.75573141792967388112e-7
_C3 = 2.48015872888517045348e-5
_C4 = -1.38888888888730564116e-3
_C5 = 4.16666666666665929218e-2


@njit(cache=True, inline="always", error_model="numpy")
def sincos(x):
    """(sin x, cos x) for radians |x| < 1e8. Written with selects, not branches, so a
    loop around it vectorises."""
    neg = x < 0.0
    ax = -x if neg else x
    j = math.floor(ax * _FOPI)
    j = j + (j - 2.0 * math.floor(j * 0.5))  # odd octant: move to the next even one
    y = j
    j = j - 8.0 * math.floor(j * 0.125)      # octant modulo 8: 0, 2, 4 or 6
    upper = j > 3.0
    j = j - 4.0 if upper else j
    sign_s = -1.0 if neg != upper else 1.0
    sign_c = -1.0 if upper != (j > 1.0) else 1.0
    z = ((ax - y * _DP1) - y * _DP2) - y * _DP3
    zz = z * z
    sp = z + z * zz * (((((_S0 * zz + _S1) * zz + _S2) * zz + _S3) * zz + _S4) * zz + _S5)
    cp = 1.0 - 0.5 * zz + zz * zz * (((((_C0 * zz + _C1) * zz + _C2) * zz + _C3) * zz + _C4) * zz + _C5)
    swap = j == 2.0
    return sign_s * (cp if swap else sp), sign_c * (sp if swap else cp)


_P0 = -8.750608600031904122785e-1
_P1 = -1.615753718733365076637e1
_P2 = -7.500855792314704667340e1
_P3 = -1.228866684490136173410e2
_P4 = -6.485021904942025371773e1
_Q0 = 2.485846490142306297962e1
_Q1 = 1.650270098316988542046e2
_Q2 = 4.328810604912902668951e2
_Q3 = 4.853903996359136964868e2
_Q4 = 1.945506571482613964425e2
_T3P8 = 2.41421356237309504880  # tan(3π/8)
_MOREBITS = 6.123233995736765886130e-17
_PIO2 = 1.57079632679489661923
_PIO4 = 7.85398163397448309616e-1
_PI = 3.14159265358979323846


@njit(cache=True, inline="always", error_model="numpy")
def atan2(y, x):
    """Quadrant-correct arctangent of y/x in radians, [−π, π]; selects, not branches."""
    ay = -y if y < 0.0 else y
    ax = -x if x < 0.0 else x
    swap = ay > ax
    num = ax if swap else ay
    den = ay if swap else ax
    r = num / den if den > 0.0 else 0.0      # in [0, 1]
    big = r > 0.66
    xr = (r - 1.0) / (r + 1.0) if big else r
    z = xr * xr
    p = (((_P0 * z + _P1) * z + _P2) * z + _P3) * z + _P4
    q = ((((z + _Q0) * z + _Q1) * z + _Q2) * z + _Q3) * z + _Q4
    core = xr * (z * p / q) + xr
    a = (_PIO4 + (core + 0.5 * _MOREBITS)) if big else core
    a = (_PIO2 - a) + _MOREBITS if swap else a
    a = (_PI - a) + 2.0 * _MOREBITS if x < 0.0 else a
    return -a if y < 0.0 else a
