"""The project's C warning flags, for the Python code that compiles C.

They live in two plain files that the Makefile reads as well (its ``WARN``),
so that every build uses one list: ``mk/warn-base.flags`` for any C the
project compiles (test programs, generated code) and ``mk/warn-core.flags``,
added for the firmware core and the node programs.  Each file holds
whitespace-separated flags and nothing else.
"""

from __future__ import annotations

import functools
from pathlib import Path

MK = Path(__file__).resolve().parent.parent / "mk"
BASE_FILE = MK / "warn-base.flags"
CORE_FILE = MK / "warn-core.flags"


@functools.cache
def _read(path: Path) -> tuple[str, ...]:
    return tuple(path.read_text().split())


def warn_base() -> tuple[str, ...]:
    """The Makefile's WARN_BASE: ``-std=c99`` and the warnings for any C."""
    return _read(BASE_FILE)


def warn_core(*, werror: bool = True) -> tuple[str, ...]:
    """The Makefile's WARN: the firmware's flags (without ``-Werror`` when
    ``werror`` is false, for analysers that report warnings themselves)."""
    flags = _read(BASE_FILE) + _read(CORE_FILE)
    return flags if werror else tuple(f for f in flags if f != "-Werror")
