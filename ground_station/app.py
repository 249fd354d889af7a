"""The Textual console: map, robot table, cost sparkline, command line.

Redraws are throttled (``redraw_hz``, 5 Hz by default) and only happen when
the model changed; MAVLink is read by ``Link``'s worker thread."""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from rich.style import Style
from rich.text import Text
from textual.app import App, ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.css.query import NoMatches
from textual.widgets import Footer, Input, Sparkline, Static

from ground_station import figures, mapview
from ground_station.commands import CommandCenter, CommandError, plan
from ground_station.link import Link, ReadOnlyLinkError
from ground_station.model import HARNESS_SYSID, SwarmModel
from ground_station.widgets import Rows, RowsView

HB_STALE_S = 3.0
GEO_HZ = 2.0  # cells, disagreement and map at most this often (unless forced)
BOLD = Style(bold=True)
RED = Style(color="red")
COLUMNS = ("robot", "pose x, y (m)", "arm", "|C-p| mm", "|a-a*|", "disagr", "rx/s",
           "bad r/c/l", "hb s", "step")
WIDTHS = (6, 20, 4, 8, 8, 8, 5, 11, 6, 6)


def _row(cells: tuple[str, ...]) -> str:
    """One fixed-width table row (the robot column left-aligned)."""
    out = [cells[0].ljust(WIDTHS[0])]
    out += [c.rjust(w) for c, w in zip(cells[1:], WIDTHS[1:], strict=True)]
    return " ".join(out)


@dataclass
class FrameStats:
    """Measured by every redraw: how long it took and how old the oldest
    change it showed was (worker -> screen latency)."""

    frame_s: list[float] = field(default_factory=list)
    latency_s: list[float] = field(default_factory=list)
    map_frame_s: list[float] = field(default_factory=list)  # frames that redrew the map

    def add(self, frame: float, latency: float | None, with_map: bool = False) -> None:
        self.frame_s.append(frame)
        if with_map:
            self.map_frame_s.append(frame)
            del self.map_frame_s[:-2000]
        if latency is not None:
            self.latency_s.append(latency)
        del self.frame_s[:-2000]
        del self.latency_s[:-2000]


class Console(App[None]):
    CSS = """
    #top { height: 1fr; }
    #left { width: 3fr; }
    #map { height: 1fr; }
    #costrow { height: 3; }
    #cost { height: 2; }
    #right { width: 4fr; }
    #log { height: 9; border-top: solid $accent; }
    #cmd { dock: bottom; }
    #status { height: 1; background: $boost; }
    """
    AUTO_FOCUS: ClassVar[str | None] = None  # keys are commands until ':' opens the line
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("a", "cmd('arm all')", "arm all"),
        Binding("x", "cmd('disarm all')", "disarm all"),
        Binding("l", "cmd('land all')", "land all"),
        Binding("p", "cmd('params all')", "params"),
        Binding("f", "cmd('save')", "save figures"),
        Binding("colon", "focus_cmd", "command"),
        Binding("escape", "blur_cmd", "leave command line", show=False),
        Binding("q", "quit", "quit"),
    ]

    def __init__(self, model: SwarmModel, link: Link | None, *, title: str = "covctl",
                 redraw_hz: float = 5.0, ack_timeout_s: float = 1.5, retries: int = 2,
                 figures_dir: Path = Path("gcs-figures")) -> None:
        super().__init__()
        self.model = model
        self.link = link
        self.conn_title = title
        self.redraw_hz = redraw_hz
        self.figures_dir = figures_dir
        self.stats = FrameStats()
        self.commands = CommandCenter(self._send, timeout_s=ack_timeout_s, retries=retries)
        model.ack_listeners.append(self.commands.answer)
        self._shown_version = -1
        self._shown_log = -1
        self.map_layout: mapview.Layout | None = None
        self._asked: dict[int, float] = {}
        self._geo_key: tuple[object, ...] = ()
        self._geo_version = -1
        self._geo_t = 0.0
        self._dis: dict[int, float] = {}  # PARAM_REQUEST_LIST sent (system id -> time)
        self.mod: Any = None

    # ---------------------------------------------------------------- layout
    def compose(self) -> ComposeResult:
        yield Static("", id="status")
        with Horizontal(id="top"):
            with Vertical(id="left"):
                yield RowsView("waiting for the environment (ENV_* parameters or --run-dir)",
                               id="map")
                with Vertical(id="costrow"):
                    yield Static("cost H", id="costlabel")
                    yield Sparkline([], id="cost")
            with VerticalScroll(id="right"):
                yield RowsView(id="table", fit_height=True)
        yield Static("", id="log")
        yield Input(placeholder="command (help): arm 3, set all COV_GAMMA 0.5, kill 4, ...",
                    id="cmd")
        yield Footer()

    def on_mount(self) -> None:
        from covwire import mavlink_dialect

        self.mod = mavlink_dialect.load()
        if self.link is not None and not self.link.thread.is_alive() \
                and not self.link.stop_event.is_set():
            self.link.start()
        self.set_interval(1.0 / self.redraw_hz, self.redraw)
        self.set_interval(0.1, self.commands.poll)

    def on_unmount(self) -> None:
        if self.link is not None:
            self.link.stop()

    # ---------------------------------------------------------------- commands
    def _send(self, msg: Any) -> None:
        if self.link is None:
            raise ReadOnlyLinkError("no link")
        self.link.send(msg)

    def action_focus_cmd(self) -> None:
        self.query_one("#cmd", Input).focus()

    def action_blur_cmd(self) -> None:
        self.set_focus(None)

    def action_cmd(self, text: str) -> None:
        self.run_command(text)

    def on_input_submitted(self, event: Input.Submitted) -> None:
        text = event.value
        event.input.value = ""
        self.set_focus(None)
        self.run_command(text)

    def run_command(self, text: str) -> None:
        with self.model.lock:
            known = sorted(self.model.robots)
        try:
            p = plan(text, self.mod, known)
        except CommandError as e:
            self.commands._out(time.monotonic(), f"{text!r}: {e}", False)
            self.redraw(force=True)
            return
        if p.info:
            self.commands._out(time.monotonic(), p.info, None)
        if p.save_dir is not None:
            out = Path(p.save_dir)
            try:
                paths = figures.save(self.model, out)
                self.commands._out(time.monotonic(),
                                   "saved " + ", ".join(str(x) for x in paths), True)
            except OSError as e:
                self.commands._out(time.monotonic(), f"save {out}: {e}", False)
        if any(key[1].startswith("param:HIL_A") for _, key, _, _ in p.sends):
            with self.model.lock:
                self.model.truth_staging = True
        for target, key, label, msg in p.sends:
            try:
                self.commands.submit(target, key, label, msg)
            except ReadOnlyLinkError as e:
                self.commands.pending.pop(key, None)
                self.commands._out(time.monotonic(), f"{label}: not sent ({e})", False)
            except OSError as e:
                self.commands.pending.pop(key, None)
                self.commands._out(time.monotonic(), f"{label}: not sent ({e})", False)
        self.redraw(force=True)

    # ---------------------------------------------------------------- drawing
    def _ask_params(self) -> None:
        """The environment and basis come from a robot's ENV_* / BAS_*
        parameters, the truth from the harness's HIL_A*: ask for them (every
        3 s until known; not a command, so no signature is needed)."""
        if self.link is None or self.link.replay is not None:
            return
        m = self.model
        with m.lock:
            want = []
            if m.env is None and m.robots:
                want.append(min(m.robots))
            if m.harness is not None and not m.harness.params:
                want.append(HARNESS_SYSID)
        now = time.monotonic()
        for sysid in want:
            if now - self._asked.get(sysid, -1e9) < 3.0:
                continue
            self._asked[sysid] = now
            with contextlib.suppress(OSError):
                self.link.send(self.mod.MAVLink_param_request_list_message(sysid, 1))

    def redraw(self, force: bool = False) -> None:
        try:
            self.query_one("#map", RowsView)
        except NoMatches:
            return  # the screen is being torn down (the app is exiting): nothing to draw on
        self._ask_params()
        t0 = time.perf_counter()
        log_n = len(self.commands.log)
        if not force and self.model.version == self._shown_version \
                and log_n == self._shown_log:
            return
        with self.model.lock:
            dirty = self.model.dirty_since
            self.model.dirty_since = None
            self._shown_version = self.model.version
            self._shown_log = log_n
            status, table, map_text, cost, events = self._build(force)
        self.query_one("#status", Static).update(status)
        self.query_one("#table", RowsView).set_rows(table)
        if map_text is not None:
            self.query_one("#map", RowsView).set_rows(map_text)
        if cost:
            self.query_one("#cost", Sparkline).data = cost
            self.query_one("#costlabel", Static).update(
                f"cost H (last {cost[-1]:.4g}, {len(cost)} samples)")
        self.query_one("#log", Static).update(events)
        self.call_after_refresh(self._frame_done, t0, dirty, map_text is not None)

    def _frame_done(self, t0: float, dirty: float | None, with_map: bool) -> None:
        """After the screen was refreshed: the frame's time (build, update,
        layout and render) and how old the oldest change it shows was."""
        now = time.monotonic()
        self.stats.add(time.perf_counter() - t0, None if dirty is None else now - dirty,
                       with_map)

    def _build(self, force: bool = False) -> tuple[Text, Rows, Rows | None, list[float], Text]:
        m = self.model
        ids = sorted(m.robots)
        rate = self.link.rate() if self.link is not None else 0.0
        harness = "harness: "
        h = m.harness
        if h is not None and h.last_heartbeat is not None:
            harness += f"heartbeat {m.clock - h.last_heartbeat:.1f} s ago"
            if h.link:
                harness += (f", refused unsigned {h.link['radio_unsigned']} bad-sig "
                            f"{h.link['radio_bad_sig']} replay {h.link['radio_replay']}")
        else:
            harness += "not seen"
        status = Text(f" {self.conn_title} | {len(ids)} robots | {m.messages} msgs "
                      f"({rate:.0f}/s) | bad frames {m.bad_frames} | {harness} | env: "
                      f"{m.env_source or 'unknown'}", no_wrap=True, overflow="ellipsis")
        # the geometry (cells, disagreement, map) at most GEO_HZ: positions and
        # a-hat change once per control step, not with every message
        mw = self.query_one("#map", RowsView)
        size = (mw.size.width, mw.size.height)
        now_w = time.monotonic()
        stale_ids = tuple(i for i in ids if m.robots[i].last_heartbeat is None
                          or m.clock - (m.robots[i].last_heartbeat or 0.0) > HB_STALE_S)
        key = (tuple(ids), id(m.env), size, stale_ids)
        geo = force or key != self._geo_key or (
            m.geo_version != self._geo_version and now_w - self._geo_t >= 1.0 / GEO_HZ)
        if geo:
            self._geo_key, self._geo_version, self._geo_t = key, m.geo_version, now_w
            cells = m.cells() if m.env is not None else {}
            self._dis = m.disagreement(cells) if cells else {}
        dis = self._dis
        tab: Rows = [[(_row(COLUMNS), BOLD)]]
        for rid in ids:
            r = m.robots[rid]
            if r.pos is None:
                pose = "-"
            elif r.z is not None:
                pose = f"{r.pos[0]:.3f}, {r.pos[1]:.3f}, z {r.z:.2f}"
            else:
                pose = f"{r.pos[0]:.3f}, {r.pos[1]:.3f}"
            cd = r.centroid_dist
            pe = m.param_error(r)
            age = None if r.last_heartbeat is None else m.clock - r.last_heartbeat
            hb = "-" if age is None else f"{age:.1f}"
            stale = age is None or age > HB_STALE_S
            tab.append([(_row((
                f"{mapview.glyph(rid)} {rid}", pose, "yes" if r.armed else "no",
                "-" if cd is None else f"{cd * 1e3:.1f}",
                "-" if pe is None else f"{pe:.1f}",
                "-" if rid not in dis else f"{dis[rid]:.0f}",
                "-" if r.rx_rate is None else f"{r.rx_rate:.0f}",
                f"{r.bad_radio}/{r.bad_can}/{r.link_bad_total}", hb, str(r.step))),
                RED if stale else None)])
        map_text = None
        if m.env is not None and geo:
            mw_w = max(20, mw.size.width or 60)
            mw_h = max(8, mw.size.height or 20)
            pos = np.array([m.robots[i].pos for i in ids if m.robots[i].pos is not None],
                           dtype=np.float64).reshape(-1, 2)
            drawn = [i for i in ids if m.robots[i].pos is not None]
            now = m.clock
            mi = mapview.MapInput(
                env=m.env, ids=drawn, pos=pos,
                stale=[m.robots[i].last_heartbeat is None
                       or now - (m.robots[i].last_heartbeat or 0.0) > HB_STALE_S
                       for i in drawn],
                a_hat=[m.robots[i].a_hat for i in drawn],
                quad_z=[m.robots[i].z if m.robots[i].is_quad else None for i in drawn],
                mu=m.basis_mu, sigma=m.basis_sigma, half_angle=m.cam_fov.theta1,
                fov=[m.fov_of(m.robots[i]) if m.robots[i].is_quad else None for i in drawn],
                heading=[m.robots[i].heading for i in drawn])
            map_text, self.map_layout = mapview.render_rows(mi, mw_w, mw_h)
        cost = [c for _, c in m.cost if math.isfinite(c)]
        ev = Text(no_wrap=True, overflow="ellipsis")
        lines: list[tuple[str, str | None]] = []
        for o in self.commands.log[-5:]:
            lines.append((o.text, None if o.ok is None else "green" if o.ok else "bold red"))
        for e in list(m.events)[-3:]:
            lines.append((e.text, "grey62"))
        for k, (s, st) in enumerate(lines):
            ev.append(s, style=st)
            if k < len(lines) - 1:
                ev.append("\n")
        return status, tab, map_text, cost, ev
