"""The map as characters: the environment, each ground robot's Voronoi cell
(nearest robot per character cell: the same partition shapely computes)
shaded by phi_hat of that robot's own a-hat (braille characters of 0..8
dots, denser where phi_hat is higher), cell edges, quad-rotor fields of
view (a ring: a circle, or a rectangle turned by the robot's yaw), and one
glyph per robot.  Few style changes per row, so a 64-robot
map draws quickly."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import shapely
from rich.style import Style
from rich.text import Text
from shapely.geometry import Polygon

from ground_station import geometry

FArray = npt.NDArray[np.float64]
GLYPHS = "123456789ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz@$%&"
EDGE = "+"
SHADE_CHARS = " ⠁⠃⠇⠏⠟⠿⡿⣿"  # 0..8 dots
BORDER = "#"
FOV = "o"
SHADE_STYLE = Style(color="green")
ROBOT_STYLE = Style(color="bright_yellow", bold=True)
DEAD_STYLE = Style(color="red", bold=True)
EDGE_STYLE = SHADE_STYLE  # one span for shading and edges
BORDER_STYLE = Style(color="white", bold=True)
FOV_STYLE = Style(color="cyan")


def glyph(rid: int) -> str:
    """The map glyph of robot ``rid`` (1-based): 1-9, A-Z, a-z, then symbols."""
    return GLYPHS[(rid - 1) % len(GLYPHS)]


@dataclass
class MapInput:
    env: Polygon
    ids: list[int]
    pos: FArray  # n x 2
    stale: list[bool]  # no heartbeat lately: drawn in red
    a_hat: list[FArray | None]
    quad_z: list[float | None]
    mu: FArray | None
    sigma: FArray | None
    half_angle: float  # a quad's circular field of view unless fov says otherwise
    fov: list[geometry.FieldOfView | None] | None = None  # per robot, as its node reports
    heading: list[float | None] | None = None  # yaw (rad), turns a rectangular field of view


@dataclass
class Layout:
    """Character grid over the environment's bounds (characters are about
    twice as tall as wide, so a metre takes twice as many columns)."""

    cols: int
    rows: int
    x0: float
    y1: float
    dx: float
    dy: float

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of a point; row 0 is the top (north)."""
        c = int((x - self.x0) / self.dx)
        r = int((self.y1 - y) / self.dy)
        return min(max(r, 0), self.rows - 1), min(max(c, 0), self.cols - 1)


def layout(env: Polygon, width: int, height: int) -> Layout:
    minx, miny, maxx, maxy = env.bounds
    w, h = max(maxx - minx, 1e-6), max(maxy - miny, 1e-6)
    # square metres on screen: dx = 2 dy (in characters)
    scale = min(width / (2.0 * w), height / h)  # rows per metre
    cols = max(4, min(width, round(2.0 * w * scale)))
    rows = max(2, min(height, round(h * scale)))
    return Layout(cols, rows, minx, maxy, w / cols, h / rows)


Rows = list[list[tuple[str, Style | None]]]


def render(m: MapInput, width: int, height: int) -> tuple[Text, Layout]:
    """The map as one rich Text (rows joined by newlines)."""
    rows, lay = render_rows(m, width, height)
    text = Text(no_wrap=True, overflow="crop")
    for k, row in enumerate(rows):
        for seg, st in row:
            text.append(seg, style=st)
        if k < len(rows) - 1:
            text.append("\n")
    return text, lay


def render_rows(m: MapInput, width: int, height: int) -> tuple[Rows, Layout]:
    """The map as rows of (text, style) runs."""
    lay = layout(m.env, width, height)
    xs = lay.x0 + (np.arange(lay.cols) + 0.5) * lay.dx
    ys = lay.y1 - (np.arange(lay.rows) + 0.5) * lay.dy
    gx, gy = np.meshgrid(xs, ys)
    q = np.column_stack([gx.ravel(), gy.ravel()])
    inside = np.asarray(shapely.contains_xy(m.env, q[:, 0], q[:, 1])).reshape(lay.rows, lay.cols)
    chars = np.full((lay.rows, lay.cols), " ", dtype="<U1")
    shade = np.full((lay.rows, lay.cols), -1, dtype=np.int64)
    styles: dict[tuple[int, int], Style] = {}  # FOV rings
    ground = [k for k in range(len(m.ids)) if m.quad_z[k] is None]
    if ground:
        p = m.pos[ground]
        d2 = ((q[:, None, :] - p[None, :, :]) ** 2).sum(axis=2)
        owner = np.argmin(d2, axis=1).reshape(lay.rows, lay.cols)
        phi = np.zeros(q.shape[0])
        have = m.mu is not None and m.sigma is not None
        if have:
            assert m.mu is not None and m.sigma is not None
            k_all = geometry.basis(m.mu, m.sigma, q)
            flat_owner = owner.ravel()
            for gi, k in enumerate(ground):
                a = m.a_hat[k]
                if a is None or len(a) != k_all.shape[1]:
                    continue
                sel = flat_owner == gi
                phi[sel] = k_all[sel] @ a
        phi2 = phi.reshape(lay.rows, lay.cols)
        top = float(phi2[inside].max()) if have and inside.any() else 0.0
        if top > 0:
            shade = np.where(inside, np.clip((phi2 / top * (len(SHADE_CHARS) - 1)).round(), 0,
                                             len(SHADE_CHARS) - 1), -1).astype(np.int64)
        else:
            shade = np.where(inside, 0, -1)
        lut = np.array(list(SHADE_CHARS))
        chars = np.where(shade >= 0, lut[np.maximum(shade, 0)], chars)
        edge = np.zeros_like(inside)
        edge[:, :-1] |= owner[:, :-1] != owner[:, 1:]
        edge[:-1, :] |= owner[:-1, :] != owner[1:, :]
        chars[edge & inside] = EDGE
    border = np.zeros_like(inside)
    border[:, :-1] |= inside[:, :-1] != inside[:, 1:]
    border[:-1, :] |= inside[:-1, :] != inside[1:, :]
    border[:, 0] |= inside[:, 0]
    border[:, -1] |= inside[:, -1]
    border[0, :] |= inside[0, :]
    border[-1, :] |= inside[-1, :]
    chars[border & inside] = BORDER
    circle = geometry.FieldOfView(rect=False, theta1=m.half_angle)
    for k in range(len(m.ids)):
        z = m.quad_z[k]
        if z is None:
            continue
        fov = (m.fov[k] if m.fov is not None else None) or circle
        psi = (m.heading[k] if m.heading is not None else None) or 0.0
        dist = fov.boundary_distance(q, float(m.pos[k, 0]), float(m.pos[k, 1]), z, psi)
        ring = dist.reshape(lay.rows, lay.cols) <= 0.5 * max(lay.dx, lay.dy)
        chars[ring] = FOV
        for rc in zip(*np.nonzero(ring), strict=True):
            styles[(int(rc[0]), int(rc[1]))] = FOV_STYLE
    fg = np.zeros((lay.rows, lay.cols), dtype=np.int64)  # index into FG
    fg[chars == EDGE] = 1
    fg[chars == BORDER] = 2
    for (r, c), st in styles.items():
        fg[r, c] = 3 if st is FOV_STYLE else 4
    for k, rid in enumerate(m.ids):
        r, c = lay.cell_of(float(m.pos[k, 0]), float(m.pos[k, 1]))
        chars[r, c] = glyph(rid)
        fg[r, c] = 5 if m.stale[k] else 4
    rows: Rows = []
    for r in range(lay.rows):
        row = fg[r]
        cuts = [0, *(np.nonzero(row[1:] != row[:-1])[0] + 1).tolist(), lay.cols]
        line = "".join(chars[r].tolist())
        rows.append([(line[c0:c1], _style(int(row[c0]))) for c0, c1 in itertools.pairwise(cuts)])
    return rows, lay


FG: list[Style | None] = [SHADE_STYLE, EDGE_STYLE, BORDER_STYLE, FOV_STYLE, ROBOT_STYLE,
                          DEAD_STYLE]


def _style(code: int) -> Style | None:
    return FG[code]
