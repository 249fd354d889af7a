"""Widgets that draw pre-built rows of styled runs straight to strips (the
Line API): no markup, wrapping or content conversion per frame."""

from __future__ import annotations

from rich.segment import Segment
from rich.style import Style
from textual.strip import Strip
from textual.widget import Widget

Rows = list[list[tuple[str, Style | None]]]


class RowsView(Widget):
    DEFAULT_CSS = "RowsView { height: 1fr; }"

    def __init__(self, placeholder: str = "", *, id: str | None = None,
                 fit_height: bool = False) -> None:
        super().__init__(id=id)
        self.fit_height = fit_height
        self.rows: Rows = [[(placeholder, None)]] if placeholder else []
        self._strips: list[Strip] = []
        self._build()

    def set_rows(self, rows: Rows) -> None:
        self.rows = rows
        self._build()
        if self.fit_height and self.styles.height != len(rows):
            self.styles.height = max(1, len(rows))  # scrolls inside its container
        self.refresh()

    def _build(self) -> None:
        self._strips = [Strip([Segment(t, st) for t, st in row]) for row in self.rows]

    @property
    def plain(self) -> str:
        """What is drawn, as text (rows joined by newlines)."""
        return "\n".join("".join(t for t, _ in row) for row in self.rows)

    def render_line(self, y: int) -> Strip:
        width = self.size.width
        if y < len(self._strips):
            return self._strips[y].crop_extend(0, width, None)
        return Strip.blank(width)
