"""Operator commands: parsing what is typed, the MAVLink messages they send
(signed by the connection's signing state), and tracking each one until its
COMMAND_ACK / PARAM_VALUE arrives or it has timed out after its retries.

The harness (system id 250, protocol/README.md) takes kill/revive and the
sensory function / environment of a HIL run; robots take the rest."""

from __future__ import annotations

import re
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from covwire import params
from ground_station.model import HARNESS_SYSID

MAV_CMD_NAV_LAND = 21
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_USER_1 = 31010  # harness: kill (param2 = 0) / revive (param2 = 1) robot param1
MAV_CMD_USER_2 = 31011  # harness: apply the staged HIL_A* sensory parameters
MAV_CMD_USER_3 = 31012  # harness: apply the staged HIL_ENV_* environment
MAV_PARAM_TYPE_REAL32 = 9
Q16_HALF_LSB = 0.5 / 65536.0
RESULTS = {0: "ACCEPTED", 1: "TEMPORARILY_REJECTED", 2: "DENIED", 3: "UNSUPPORTED",
           4: "FAILED", 5: "IN_PROGRESS", 6: "CANCELLED"}
COMMAND_NAMES = {MAV_CMD_NAV_LAND: "NAV_LAND", MAV_CMD_COMPONENT_ARM_DISARM: "ARM_DISARM",
                 MAV_CMD_USER_1: "HIL kill/revive", MAV_CMD_USER_2: "HIL apply sensory",
                 MAV_CMD_USER_3: "HIL apply environment"}
HELP = ("commands: arm|start N|all, disarm|stop N|all, land N|all, set N|all NAME VALUE, "
        "params N|all, kill N, revive N, sensory A0 A1 ..., env X,Y X,Y X,Y ..., "
        "save [DIR], help")


class CommandError(ValueError):
    """What was typed is not a command; the text says what was expected."""


@dataclass
class Pending:
    key: tuple[int, str]
    label: str
    msg: Any
    sent_at: float
    tries: int = 1
    done: bool = False
    result: str = ""
    on_done: Callable[[Pending], None] | None = None


@dataclass
class Outcome:
    """One line of the command log."""

    t: float
    text: str
    ok: bool | None  # None: still waiting


@dataclass
class Planned:
    """A parsed command: messages to send (target, key, label, message) or a
    local action (save)."""

    sends: list[tuple[int, tuple[int, str], str, Any]] = field(default_factory=list)
    save_dir: str | None = None
    info: str | None = None


def _targets(word: str, known: Sequence[int]) -> list[int]:
    if word == "all":
        if not known:
            raise CommandError("'all': no robot seen yet")
        return list(known)
    if not word.isdigit() or not 1 <= int(word) <= 249:
        raise CommandError(f"{word!r}: expected a robot id 1..249 or 'all'")
    return [int(word)]


def _floats(words: Sequence[str], what: str) -> list[float]:
    out = []
    for w in words:
        try:
            out.append(float(w))
        except ValueError as e:
            raise CommandError(f"{what}: {w!r} is not a number") from e
    return out


def _node_param(name: str) -> str:
    """``name`` if some robot type has that parameter (protocol/params/*.toml),
    else a CommandError saying so (with the nearest name of each type)."""
    if params.any_robot_has(name):
        return name
    why = "; ".join(str(params.UnknownParameterError(r, name, params.spec(r).names))
                    for r in params.ROBOTS)
    raise CommandError(f"set: {why}")


def plan(text: str, mod: Any, known: Sequence[int]) -> Planned:
    """The messages a typed command sends (``mod``: the dialect module)."""
    words = text.replace(";", " ").split()
    if not words:
        raise CommandError("empty command; " + HELP)
    verb, args = words[0].lower(), words[1:]
    p = Planned()

    def cmd(target: int, command: int, label: str, *params: float) -> None:
        ps = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
        msg = mod.MAVLink_command_long_message(target, 1, command, 0, *ps)
        p.sends.append((target, (target, f"cmd{command}"), label, msg))

    def pset(target: int, name: str, value: float, label: str) -> None:
        if not re.fullmatch(r"[A-Z0-9_]{1,16}", name):
            raise CommandError(f"parameter {name!r}: expected 1..16 of A-Z 0-9 _")
        msg = mod.MAVLink_param_set_message(target, 1, name.encode(), value,
                                            MAV_PARAM_TYPE_REAL32)
        p.sends.append((target, (target, f"param:{name}"), label, msg))

    if verb in ("arm", "start", "disarm", "stop"):
        if len(args) != 1:
            raise CommandError(f"{verb}: expected {verb} N|all")
        on = 1.0 if verb in ("arm", "start") else 0.0
        for t in _targets(args[0], known):
            cmd(t, MAV_CMD_COMPONENT_ARM_DISARM, f"{verb} robot {t}", on)
    elif verb in ("land", "park"):
        if len(args) != 1:
            raise CommandError(f"{verb}: expected {verb} N|all")
        for t in _targets(args[0], known):
            cmd(t, MAV_CMD_NAV_LAND, f"land robot {t}")
    elif verb == "set":
        if len(args) != 3:
            raise CommandError("set: expected set N|all NAME VALUE")
        (value,) = _floats(args[2:], "set VALUE")
        name = _node_param(args[1].upper())
        for t in _targets(args[0], known):
            pset(t, name, value, f"set robot {t} {name} = {value:g}")
    elif verb == "params":
        if len(args) != 1:
            raise CommandError("params: expected params N|all")
        for t in _targets(args[0], known):
            p.sends.append((t, (t, "list"), f"parameters of robot {t}",
                            mod.MAVLink_param_request_list_message(t, 1)))
    elif verb in ("kill", "revive"):
        if len(args) != 1 or not args[0].isdigit():
            raise CommandError(f"{verb}: expected {verb} N (a robot id)")
        rid = int(args[0])
        cmd(HARNESS_SYSID, MAV_CMD_USER_1, f"{verb} robot {rid}", float(rid),
            1.0 if verb == "revive" else 0.0)
    elif verb == "sensory":
        a = _floats(" ".join(args).replace(",", " ").split(), "sensory")
        if not 1 <= len(a) <= 16:
            raise CommandError("sensory: expected 1..16 values A0 A1 ...")
        pset(HARNESS_SYSID, "HIL_A_N", float(len(a)), f"HIL_A_N = {len(a)}")
        for k, v in enumerate(a):
            pset(HARNESS_SYSID, f"HIL_A{k}", v, f"HIL_A{k} = {v:g}")
        cmd(HARNESS_SYSID, MAV_CMD_USER_2, "apply sensory a")
    elif verb == "env":
        pts = []
        for w in args:
            xy = w.split(",")
            if len(xy) != 2:
                raise CommandError(f"env: {w!r}: expected X,Y")
            pts.append(_floats(xy, "env"))
        if not 3 <= len(pts) <= 16:
            raise CommandError("env: expected 3..16 vertices X,Y")
        pset(HARNESS_SYSID, "HIL_ENV_N", float(len(pts)), f"HIL_ENV_N = {len(pts)}")
        for k, (x, y) in enumerate(pts):
            pset(HARNESS_SYSID, f"HIL_ENV_X{k}", x, f"HIL_ENV_X{k} = {x:g}")
            pset(HARNESS_SYSID, f"HIL_ENV_Y{k}", y, f"HIL_ENV_Y{k} = {y:g}")
        cmd(HARNESS_SYSID, MAV_CMD_USER_3, "apply environment")
    elif verb == "save":
        p.save_dir = args[0] if args else "gcs-figures"
    elif verb in ("help", "?"):
        p.info = HELP
    else:
        raise CommandError(f"{verb!r}: unknown command; {HELP}")
    return p


class CommandCenter:
    """Sends messages through ``send`` and matches answers (``answer`` is
    called by the model for every COMMAND_ACK and PARAM_VALUE); ``poll``
    retries and times out."""

    def __init__(self, send: Callable[[Any], None], timeout_s: float = 1.5,
                 retries: int = 2, clock: Callable[[], float] = time.monotonic) -> None:
        self._send = send
        self.timeout_s = timeout_s
        self.retries = retries
        self.clock = clock
        self.lock = threading.Lock()
        self.pending: dict[tuple[int, str], Pending] = {}
        self.log: list[Outcome] = []
        self.sent = 0
        self.round_trips: list[float] = []

    def submit(self, target: int, key: tuple[int, str], label: str, msg: Any) -> None:
        with self.lock:
            now = self.clock()
            self.pending[key] = Pending(key, label, msg, now)
            self._out(now, f"{label}: sent", None)
        self._send(msg)
        self.sent += 1

    def answer(self, sysid: int, msg: Any) -> None:
        name = msg.get_type()
        if name == "COMMAND_ACK":
            key = (sysid, f"cmd{msg.command}")
        elif name == "PARAM_VALUE":
            pid = msg.param_id
            pid = pid.decode(errors="replace") if isinstance(pid, bytes | bytearray) else pid
            key = (sysid, f"param:{pid.rstrip(chr(0))}")
            if key not in self.pending:
                key = (sysid, "list")
        else:
            return
        with self.lock:
            p = self.pending.pop(key, None)
            if p is None:
                return
            now = self.clock()
            self.round_trips.append(now - p.sent_at)
            if name == "COMMAND_ACK":
                res = RESULTS.get(int(msg.result), f"result {msg.result}")
                ok = int(msg.result) == 0
                why = "" if ok else f" (refused: {_reason(int(msg.result))})"
                self._out(now, f"{p.label}: COMMAND_ACK {res}{why}", ok)
            elif key[1] == "list":
                self._out(now, f"{p.label}: PARAM_VALUE stream ({msg.param_count} "
                          "parameters)", True)
            else:
                want = float(p.msg.param_value)
                got = float(msg.param_value)
                # the nodes hold Q16.16: an echo within half an LSB is the value set
                ok = abs(got - want) <= Q16_HALF_LSB + 1e-6 * abs(want)
                tail = "" if ok else f" (refused: the value in force is {got:g}, not {want:g})"
                self._out(now, f"{p.label}: PARAM_VALUE {_pid(msg)} = {got:g}{tail}", ok)

    def poll(self) -> None:
        resend = []
        with self.lock:
            now = self.clock()
            for key, p in list(self.pending.items()):
                if now - p.sent_at < self.timeout_s:
                    continue
                if p.tries > self.retries:
                    del self.pending[key]
                    self._out(now, f"{p.label}: no answer after {p.tries} tries of "
                              f"{self.timeout_s:g} s (refused or not received: an unsigned "
                              "or wrongly signed command is dropped without an ACK)", False)
                    continue
                p.tries += 1
                p.sent_at = now
                if hasattr(p.msg, "confirmation"):
                    p.msg.confirmation = min(255, p.tries - 1)
                resend.append(p.msg)
        for m in resend:
            self._send(m)
            self.sent += 1

    def _out(self, t: float, text: str, ok: bool | None) -> None:
        self.log.append(Outcome(t, text, ok))
        del self.log[:-200]


def _pid(msg: Any) -> str:
    pid = msg.param_id
    pid = pid.decode(errors="replace") if isinstance(pid, bytes | bytearray) else pid
    return str(pid).rstrip("\x00")


def _reason(result: int) -> str:
    return {1: "temporarily rejected, try again", 2: "denied by the receiver",
            3: "not supported by the receiver", 4: "the receiver failed to carry it out",
            6: "cancelled"}.get(result, RESULTS.get(result, str(result)))
