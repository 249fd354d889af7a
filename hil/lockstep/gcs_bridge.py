"""The harness end of the ground station: the HIL's UDP telemetry socket also
receives, so a console (or MAVProxy) that replies to the harness's address
can command the run (protocol/README.md, "Ground station and harness").

* Messages addressed to a robot (target_system 1..N) go to that robot's radio
  as received (the node verifies the signature itself and answers with
  COMMAND_ACK / PARAM_VALUE, which the harness forwards like all telemetry).
  A target of 0 (broadcast) goes to every live robot.
* The harness is system HARNESS_SYSID (250), component 1, with a HEARTBEAT
  and its own COVCTL_LINK_STATS every simulated second (deterministic, so the
  run record of a seed stays the same; 1 Hz of wall time at ``--pace 1``)
  once it can be commanded (a key) or a ground station has spoken to it; a
  run without either sends only the robots' telemetry.
  It takes COMMAND_LONG MAV_CMD_USER_1 (kill param2 = 0 / revive param2 = 1
  robot param1), PARAM_SET of HIL_A_N, HIL_A0..15,
  HIL_ENV_N, HIL_ENV_X0..15, HIL_ENV_Y0..15 (staged, echoed by PARAM_VALUE),
  MAV_CMD_USER_2 (apply the staged sensory a) and MAV_CMD_USER_3 (apply the
  staged environment), and answers PARAM_REQUEST_LIST / READ.
* Commands (COMMAND_LONG, COMMAND_INT, PARAM_SET,
  SET_POSITION_TARGET_LOCAL_NED) are acted on or forwarded only when signed
  with the key the harness was given (``--gcs-key``); unsigned, wrongly
  signed and replayed commands, and every command when there is no key, are
  counted and dropped without an ACK, as the nodes do.
"""

from __future__ import annotations

import hashlib
import socket
from dataclasses import dataclass, field
from typing import Any

from covwire import mavlink_dialect

HARNESS_SYSID = 250
HARNESS_COMPID = 1
MAV_CMD_USER_1 = 31010
MAV_CMD_USER_2 = 31011
MAV_CMD_USER_3 = 31012
COMMANDS = {"COMMAND_LONG", "COMMAND_INT", "PARAM_SET", "SET_POSITION_TARGET_LOCAL_NED"}
MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_UNSUPPORTED, MAV_RESULT_FAILED = 0, 2, 3, 4
MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_AUTOPILOT_INVALID = 8
MAV_STATE_ACTIVE = 4
MAV_PARAM_TYPE_REAL32 = 9
MAX_VALUES = 16
MAX_DATAGRAMS_PER_POLL = 256


@dataclass
class BridgeCounters:
    datagrams: int = 0
    messages: int = 0
    bad_frames: int = 0
    commands_accepted: int = 0
    unsigned: int = 0
    bad_sig: int = 0
    replay: int = 0
    no_key: int = 0
    bad_target: int = 0
    forwarded: int = 0
    to_dead_robot: int = 0
    harness_handled: int = 0
    sent: int = 0
    send_errors: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


@dataclass
class GcsBridge:
    """``sock``: the harness's UDP socket (made non-blocking here); ``dests``:
    where telemetry goes (udpout endpoints); ``key``: the ground station's
    signing key (None: every command is refused)."""

    sock: socket.socket | None
    dests: list[tuple[str, int]] = field(default_factory=list)
    key: bytes | None = None
    counters: BridgeCounters = field(default_factory=BridgeCounters)

    def __post_init__(self) -> None:
        self.mod = mavlink_dialect.load()
        self.parser = mavlink_dialect.mavlink(HARNESS_SYSID, HARNESS_COMPID)
        self.enc = mavlink_dialect.mavlink(HARNESS_SYSID, HARNESS_COMPID)
        self.streams: dict[tuple[int, int, int], int] = {}
        self.params: dict[str, float] = {}
        self.staged: dict[str, float] = {}
        self.gcs_addr: tuple[str, int] | None = None
        self.next_heartbeat_ms = 0
        self.status_id = 0
        self.last_command: tuple[Any, ...] | None = None  # (src, command, params) and
        self.last_result: int | None = None  # its answer, for retransmissions
        if self.sock is not None:
            self.sock.setblocking(False)

    # ---------------------------------------------------------------- output
    def send(self, buf: bytes) -> bool:
        """One telemetry frame to the endpoint(s); False if it could not go."""
        if self.sock is None:
            return False
        ok = True
        for addr in self._dests():
            try:
                self.sock.sendto(buf, addr)
                self.counters.sent += 1
            except OSError:
                self.counters.send_errors += 1
                ok = False
        return ok

    def _count(self, run: Any, sent: int) -> None:
        """The harness's own datagrams in the run's UDP totals (run record)."""
        if hasattr(run, "udp_sent"):
            run.udp_sent += sent
        per = getattr(run, "udp_sent_to", None)
        if isinstance(per, dict):
            for addr in self._dests():
                if addr in per:
                    per[addr] += 1

    def _dests(self) -> list[tuple[str, int]]:
        out = list(self.dests)
        if self.gcs_addr is not None and self.gcs_addr not in out:
            out.append(self.gcs_addr)
        return out

    def _own(self, run: Any, msg: Any) -> None:
        buf = bytes(msg.pack(self.enc))
        before = self.counters.sent
        self.send(buf)
        self._count(run, self.counters.sent - before)
        tlog = getattr(run, "tlog", None)
        if tlog is not None:
            tlog.add(int(getattr(run, "t_ms", 0)) * 1000, buf)

    # ---------------------------------------------------------------- input
    def poll(self, run: Any) -> None:
        """Once per tick: heartbeat when due, then every datagram waiting."""
        if not self.params:
            self._init_params(run)
        t_ms = int(getattr(run, "t_ms", 0))
        announce = self.key is not None or self.counters.datagrams > 0
        if announce and t_ms >= self.next_heartbeat_ms:  # simulated time: the same
            self.next_heartbeat_ms = t_ms - t_ms % 1000 + 1000  # run record for a seed
            self._heartbeat(run)
        if self.sock is None:
            return
        for _ in range(MAX_DATAGRAMS_PER_POLL):
            try:
                data, addr = self.sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return  # e.g. ICMP port unreachable reported on the next call
            self.counters.datagrams += 1
            self.gcs_addr = addr
            self.handle_datagram(run, data)

    def handle_datagram(self, run: Any, data: bytes) -> None:
        try:
            msgs = self.parser.parse_buffer(data) or []
        except Exception:  # pymavlink raises MAVError and struct errors alike
            self.counters.bad_frames += 1
            return
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                self.counters.bad_frames += 1
                continue
            self.counters.messages += 1
            buf = bytes(msg.get_msgbuf())
            tlog = getattr(run, "tlog", None)
            if tlog is not None:
                tlog.add(int(getattr(run, "t_ms", 0)) * 1000, buf)
            self.handle(run, msg, buf)

    def verify(self, msg: Any, buf: bytes) -> bool:
        """A command is signed with our key and not replayed (counts why not)."""
        if self.key is None:
            self.counters.no_key += 1
            return False
        if len(buf) < 13 or buf[0] != 0xFD or not buf[2] & 0x01:
            self.counters.unsigned += 1
            return False
        link_id = buf[-13]
        ts = int.from_bytes(buf[-12:-6], "little")
        sig = hashlib.sha256(self.key + buf[:-6]).digest()[:6]
        if sig != buf[-6:]:
            self.counters.bad_sig += 1
            return False
        stream = (link_id, msg.get_srcSystem(), msg.get_srcComponent())
        if ts <= self.streams.get(stream, -1):
            self.counters.replay += 1
            return False
        self.streams[stream] = ts
        return True

    def handle(self, run: Any, msg: Any, buf: bytes) -> None:
        name = msg.get_type()
        target = getattr(msg, "target_system", None)
        if name in COMMANDS and not self.verify(msg, buf):
            return
        if name in COMMANDS:
            self.counters.commands_accepted += 1
        if target is None:
            return  # GCS heartbeat and the like: nothing to do
        robots = getattr(run, "robots", [])
        if target == HARNESS_SYSID:
            self.counters.harness_handled += 1
            self._harness(run, msg, name)
        elif 1 <= target <= len(robots):
            self._forward(run, robots[target - 1], msg, buf)
        elif target == 0 and name not in COMMANDS:
            for r in robots:
                self._forward(run, r, msg, buf)
        else:
            self.counters.bad_target += 1

    def _forward(self, run: Any, r: Any, msg: Any, buf: bytes) -> None:
        """To the robot's radio.  A verified command is signed again with the
        run's own node key (HilRun._send, one signing stream per run, so the
        nodes' replay protection sees increasing timestamps; the ground
        station's key need not be the nodes'); without HilRun._send the frame
        goes as received."""
        if not getattr(r, "alive", False) or getattr(r, "radio", None) is None:
            self.counters.to_dead_robot += 1
            return
        self.counters.forwarded += 1
        send = getattr(run, "_send", None)
        if send is not None:
            send(r, msg, signed=msg.get_type() in COMMANDS)
            return
        sent = r.radio.queue(buf)
        tlog = getattr(run, "tlog", None)
        if sent is not None and tlog is not None:
            tlog.add(int(getattr(run, "t_ms", 0)) * 1000, sent)

    # ---------------------------------------------------------------- harness
    def _init_params(self, run: Any) -> None:
        truth = getattr(run, "field", None)
        a_true = getattr(truth, "a", None)
        a = [] if a_true is None else [float(v) for v in a_true]
        self.params["HIL_A_N"] = float(len(a))
        for k in range(MAX_VALUES):
            self.params[f"HIL_A{k}"] = a[k] if k < len(a) else 0.0
        params = getattr(run, "params", None)
        env = [] if params is None else [(float(x), float(y)) for x, y in params.env]
        self.params["HIL_ENV_N"] = float(len(env))
        for k in range(MAX_VALUES):
            x, y = env[k] if k < len(env) else (0.0, 0.0)
            self.params[f"HIL_ENV_X{k}"] = x
            self.params[f"HIL_ENV_Y{k}"] = y
        self.staged = dict(self.params)

    def _heartbeat(self, run: Any) -> None:
        self._own(run, self.mod.MAVLink_heartbeat_message(
            MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0, MAV_STATE_ACTIVE, 3))
        c = self.counters
        self._own(run, self.mod.MAVLink_covctl_link_stats_message(
            time_usec=int(getattr(run, "t_ms", 0)) * 1000, radio_rx=c.messages,
            radio_bad_crc=c.bad_frames, radio_bad_field=c.bad_target,
            radio_unsigned=c.unsigned + c.no_key, radio_bad_sig=c.bad_sig,
            radio_replay=c.replay, radio_ignored=c.to_dead_robot, can_rx=0, can_bad_frame=0,
            can_bad_field=0, can_unknown=0, tx_dropped=c.send_errors, storage_errors=0))

    def _param_names(self) -> list[str]:
        return sorted(self.params)

    def _param_value(self, run: Any, name: str, staged: bool = False) -> None:
        """PARAM_VALUE of the value in force (a list or read) or, echoing a
        PARAM_SET, of the staged value."""
        names = self._param_names()
        value = self.staged[name] if staged else self.params[name]
        self._own(run, self.mod.MAVLink_param_value_message(
            name.encode(), value, MAV_PARAM_TYPE_REAL32, len(names), names.index(name)))

    def _status(self, run: Any, severity: int, text: str) -> None:
        """STATUSTEXT; a text longer than 50 bytes goes in chunks (MAVLink 2:
        the same ``id``, ``chunk_seq`` 0, 1, ..., the last chunk shorter than
        50 bytes or empty)."""
        raw = text.encode()[:50 * 20]
        if len(raw) < 50:
            self._own(run, self.mod.MAVLink_statustext_message(severity, raw))
            return
        self.status_id = self.status_id % 65535 + 1
        for k in range(len(raw) // 50 + 1):
            self._own(run, self.mod.MAVLink_statustext_message(
                severity, raw[50 * k:50 * k + 50], self.status_id, k))

    def _ack(self, run: Any, command: int, result: int, why: str = "") -> None:
        self.last_result = result
        self._own(run, self.mod.MAVLink_command_ack_message(command, result))
        if why:
            self._status(run, 4 if result else 6, why)

    def _harness(self, run: Any, msg: Any, name: str) -> None:
        if name == "PARAM_REQUEST_LIST":
            for n in self._param_names():
                self._param_value(run, n)
        elif name == "PARAM_REQUEST_READ":
            pid = _pid(msg.param_id)
            if pid in self.staged:
                self._param_value(run, pid)
        elif name == "PARAM_SET":
            pid = _pid(msg.param_id)
            if pid in self.staged:
                self.staged[pid] = float(msg.param_value)
                self._param_value(run, pid, staged=True)
            else:
                self._status(run, 4, f"no parameter {pid}")
        elif name == "COMMAND_LONG":
            params = [float(getattr(msg, f"param{k}")) for k in range(1, 8)]
            key = (msg.get_srcSystem(), msg.get_srcComponent(), int(msg.command), *params)
            if int(msg.confirmation) > 0 and key == self.last_command \
                    and self.last_result is not None:
                # a retransmission of the command just carried out: answer
                # again, do not do it twice
                self._ack(run, int(msg.command), self.last_result)
                return
            self.last_command, self.last_result = key, None
            self._command(run, int(msg.command), params)

    def _call(self, run: Any, command: int, method: str, *args: Any) -> bool:
        fn = getattr(run, method, None)
        if fn is None:
            self._ack(run, command, MAV_RESULT_UNSUPPORTED, f"no {method} here")
            return False
        try:
            ok = fn(*args)
        except (ValueError, RuntimeError) as e:
            self._ack(run, command, MAV_RESULT_DENIED, f"{e}")
            return False
        if ok is False:
            self._ack(run, command, MAV_RESULT_DENIED, f"{method} refused")
            return False
        self._ack(run, command, MAV_RESULT_ACCEPTED)
        return True

    def _command(self, run: Any, command: int, p: list[float]) -> None:
        n = len(getattr(run, "robots", []))
        if command == MAV_CMD_USER_1:
            rid = int(p[0])
            if rid != p[0] or not 1 <= rid <= n or p[1] not in (0.0, 1.0):
                self._ack(run, command, MAV_RESULT_DENIED,
                          f"kill/revive: robot 1..{n}, param2 0 or 1")
                return
            self._call(run, command, "request_revive" if p[1] == 1.0 else "request_kill", rid)
        elif command == MAV_CMD_USER_2:
            m = int(self.staged["HIL_A_N"])
            if not 1 <= m <= MAX_VALUES:
                self._ack(run, command, MAV_RESULT_DENIED, "HIL_A_N not 1..16")
                return
            a = [self.staged[f"HIL_A{k}"] for k in range(m)]
            if self._call(run, command, "request_sensory", a):
                self._commit("HIL_A")
        elif command == MAV_CMD_USER_3:
            k_n = int(self.staged["HIL_ENV_N"])
            if not 3 <= k_n <= MAX_VALUES:
                self._ack(run, command, MAV_RESULT_DENIED, "HIL_ENV_N not 3..16")
                return
            poly = [(self.staged[f"HIL_ENV_X{k}"], self.staged[f"HIL_ENV_Y{k}"])
                    for k in range(k_n)]
            if self._call(run, command, "request_environment", poly):
                self._commit("HIL_ENV")
        else:
            self._ack(run, command, MAV_RESULT_UNSUPPORTED)

    def _commit(self, prefix: str) -> None:
        for k, v in self.staged.items():
            if k.startswith(prefix):
                self.params[k] = v


def _pid(raw: Any) -> str:
    s = raw.decode(errors="replace") if isinstance(raw, bytes | bytearray) else str(raw)
    return s.rstrip("\x00")
