"""Draining every complete MAVLink message out of a pymavlink parser.

pymavlink's ``parse_buffer`` stops at the first ``parse_char`` that returns
None (a bad frame, or a message it could not decode) and leaves the complete
messages behind it in the parser's buffer until more bytes arrive: in a burst
they look lost.  :func:`parse_all` keeps parsing while the buffer shrinks.
"""

from __future__ import annotations

from typing import Any


def parse_all(mav: Any, data: bytes) -> list[Any]:
    """Every message that ``data`` completes, in order (``mav`` is a pymavlink
    ``MAVLink`` object; bad frames are counted by it as usual)."""
    out: list[Any] = []
    m = mav.parse_char(data)
    while True:
        if m is not None:
            out.append(m)
        before = mav.buf_len()
        if before == 0:
            return out
        m = mav.parse_char(b"")
        if m is None and mav.buf_len() == before:
            return out
