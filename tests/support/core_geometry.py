"""ctypes declarations of the core's geometry (covctl/geometry.h) and basis
(covctl/basis.h) functions, for their direct tests.  The struct mirrors are
the HIL binding's (hil.coverage_core); the functions have no binding there.
"""

from __future__ import annotations

import ctypes as C  # noqa: N812  (C.Structure reads like the C it mirrors)
from functools import cache

from hil.bindings.coverage_core import GEO_MAX_VERTS, Basis, Poly, Vec, load_library

FX_ONE = 1 << 16  # Q16.16
Q30_ONE = 1 << 30
Q32_ONE = 1 << 32
LSB = 1.0 / FX_ONE  # metres

GEO_OK = 0
GEO_ERR_TOO_MANY = 1
GEO_LABEL_ENV = -1

__all__ = [
    "FX_ONE", "GEO_ERR_TOO_MANY", "GEO_LABEL_ENV", "GEO_MAX_VERTS", "GEO_OK", "LSB", "Q30_ONE",
    "Q32_ONE", "Basis", "Poly", "Vec", "core", "fx", "make_poly", "poly_points",
]

_SAT = C.POINTER(C.c_uint32)


@cache
def core() -> C.CDLL:
    """The host library (ABI checked) with the geo_* and basis_* signatures set."""
    lib = load_library()
    sigs: dict[str, tuple[object, list[object]]] = {
        "geo_convexity": (C.c_int, [C.POINTER(Vec), C.c_uint]),
        "geo_cross": (C.c_int64, [Vec, Vec, Vec]),
        "geo_clip": (C.c_int, [C.POINTER(Poly), C.POINTER(Poly), Vec, C.c_int64, C.c_int16, _SAT]),
        "geo_area2": (C.c_int64, [C.POINTER(Poly)]),
        "geo_centroid": (Vec, [C.POINTER(Poly), _SAT]),
        "geo_row_span": (C.c_int, [C.POINTER(Poly), C.c_int32, C.POINTER(C.c_int32),
                                   C.POINTER(C.c_int32), _SAT]),
        "geo_contains": (C.c_int, [C.POINTER(Poly), Vec]),
        "geo_closest_point": (Vec, [C.POINTER(Poly), Vec, _SAT]),
        "geo_edge_length": (C.c_int32, [C.POINTER(Poly), C.c_uint]),
        "basis_init": (C.c_int, [C.POINTER(Basis), Vec, C.c_int32]),
        "basis_shape_d2": (C.c_int32, [C.POINTER(Basis), C.c_int64, _SAT]),
        "basis_shape": (C.c_int32, [C.POINTER(Basis), Vec, _SAT]),
        "basis_line": (None, [C.POINTER(Basis), C.c_int, C.c_int32, C.c_int32, C.c_uint,
                              C.POINTER(C.c_int32), _SAT]),
    }
    for name, (restype, argtypes) in sigs.items():
        fn = getattr(lib, name)
        fn.restype = restype
        fn.argtypes = argtypes
    return lib


def fx(v: float) -> int:
    """Q16.16 of a value in metres, rounded to nearest."""
    return round(v * FX_ONE)


def make_poly(points: list[tuple[int, int]], labels: list[int] | None = None) -> Poly:
    """A geo_poly_t from Q16.16 vertices (labels default to GEO_LABEL_ENV)."""
    p = Poly()
    p.n = len(points)
    for k, (x, y) in enumerate(points):
        p.v[k] = Vec(x, y)
        p.label[k] = GEO_LABEL_ENV if labels is None else labels[k]
    return p


def poly_points(p: Poly) -> list[tuple[int, int]]:
    """The Q16.16 vertices of a geo_poly_t."""
    return [(p.v[k].x, p.v[k].y) for k in range(p.n)]
