"""``python -m ground_station``: the operator's console (see ground_station/app.py)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ground_station import connection
from ground_station.model import RunDirError, SwarmModel


class KeyFileError(ValueError):
    pass


def read_key(path: Path) -> bytes:
    """The signing key (64 hex digits, owner-only like the nodes demand)."""
    from covwire import signing

    try:
        return signing.read_private_key_file(path)
    except ValueError as e:
        raise KeyFileError(f"--key {path}: {e}") from e


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m ground_station",
                                 description="covctl ground-station console")
    ap.add_argument("connect", nargs="?", default=None,
                    help=f"connection string (default {connection.DEFAULT}): udpin:, "
                         "udpout:, udp:, tcp:, tcpin:HOST:PORT or a serial device[,BAUD]")
    ap.add_argument("--connect", dest="connect_opt", default=None, help="same as CONNECT")
    ap.add_argument("--baud", type=int, default=None, help="serial baud rate")
    ap.add_argument("--replay", type=Path, default=None, help="replay a .tlog instead")
    ap.add_argument("--speed", type=float, default=1.0,
                    help="replay speed (x recorded rate; 0: as fast as possible)")
    ap.add_argument("--key", type=Path, default=None,
                    help="signing key file (64 hex digits, mode 0600); commands are signed")
    ap.add_argument("--run-dir", type=Path, default=None,
                    help="a run directory: environment, basis and true a from summary.json")
    ap.add_argument("--redraw-hz", type=float, default=5.0)
    ap.add_argument("--ack-timeout", type=float, default=1.5, help="s per try")
    ap.add_argument("--retries", type=int, default=2)
    ap.add_argument("--figures-dir", type=Path, default=Path("gcs-figures"))
    ap.add_argument("--screenshot", type=Path, default=None,
                    help="headless: save an SVG screenshot after --screenshot-after s, exit")
    ap.add_argument("--screenshot-after", type=float, default=3.0)
    return ap


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MAVLINK20", "1")
    args = build_parser().parse_args(argv)
    try:
        if not args.speed >= 0:  # NaN too
            raise connection.ConnectionStringError(f"--speed {args.speed}: expected >= 0")
        if not args.redraw_hz > 0:
            raise connection.ConnectionStringError("--redraw-hz: expected > 0")
        if not args.ack_timeout > 0:
            raise connection.ConnectionStringError(f"--ack-timeout {args.ack_timeout}: "
                                                   "expected > 0 s")
        if args.retries < 0:
            raise connection.ConnectionStringError(f"--retries {args.retries}: expected >= 0")
        if not args.screenshot_after >= 0:
            raise connection.ConnectionStringError(f"--screenshot-after {args.screenshot_after}"
                                                   ": expected >= 0 s")
        key = read_key(args.key) if args.key is not None else None
        if args.replay is not None:
            ep = connection.check_tlog(args.replay)
        else:
            ep = connection.parse(args.connect_opt or args.connect or connection.DEFAULT,
                                  args.baud)
        model = SwarmModel()
        if args.run_dir is not None:
            model.load_run_dir(args.run_dir)
        conn = connection.open_endpoint(ep)
    except (connection.ConnectionStringError, KeyFileError, RunDirError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    from ground_station.app import Console
    from ground_station.link import Link

    link = Link(conn, model, replay_speed=args.speed if ep.kind == "replay" else None, key=key)
    title = ep.describe() + (" (signed)" if key is not None else " (unsigned: commands "
                                                                   "will be refused)")
    app = Console(model, link, title=title, redraw_hz=args.redraw_hz,
                  ack_timeout_s=args.ack_timeout, retries=args.retries,
                  figures_dir=args.figures_dir)
    if args.screenshot is not None:
        shot: Path = args.screenshot

        def take() -> None:
            app.redraw(force=True)
            app.save_screenshot(shot.name, str(shot.parent))
            app.exit()

        app.call_later(lambda: app.set_timer(args.screenshot_after, take))
        app.run(headless=True, size=(160, 48))
    else:
        app.run()
    return 0


if __name__ == "__main__":
    sys.exit(main())
