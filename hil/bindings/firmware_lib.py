"""Loading the host firmware library (``build/host/libcovctl.so``) for the
ctypes bindings, and checking their struct mirrors against the library."""

from __future__ import annotations

import ctypes as C  # noqa: N812  (C.Structure reads like the C it mirrors)
import os
from collections.abc import Iterable
from functools import lru_cache
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DEFAULT_LIB = REPO / "build" / "host" / "libcovctl.so"


@lru_cache(maxsize=4)
def open_library(path: str | None = None) -> C.CDLL:
    """The shared library at ``path``, ``$COVCTL_LIB`` or the default build path."""
    lib_path = Path(path or os.environ.get("COVCTL_LIB", str(DEFAULT_LIB)))
    if not lib_path.exists():
        raise FileNotFoundError(f"{lib_path} not found: run `make firmware` first")
    return C.CDLL(str(lib_path))


def check_abi(
    lib: C.CDLL, size_fn: str, structs: Iterable[tuple[int, type[C.Structure]]], what: str = ""
) -> None:
    """Compare each mirror's size with what the library's ``size_fn(which)``
    reports; a mismatch means the binding and the headers disagree."""
    fn = getattr(lib, size_fn)
    fn.restype = C.c_uint32
    fn.argtypes = [C.c_uint32]
    for which, struct in structs:
        size = fn(which)
        if size != C.sizeof(struct):
            raise RuntimeError(
                f"ABI mismatch for {what}{struct.__name__}: library {size} bytes, "
                f"binding {C.sizeof(struct)} bytes"
            )
