"""The flight-controller board on a quad-rotor's CAN bus
(protocol/quadrotor_fc.dbc), emulated for the HIL: it consumes the node's
FC_ATT_CMD frames (33 Hz attitude, yaw-rate and thrust commands) and answers
each with FC_STATE_ATT (its attitude estimate: the commanded roll and pitch,
which it tracks instantly in this model, and the body's yaw) and
FC_STATE_RATE (body rates and battery voltage).  A frame that does not
decode (wrong length, a signal out of its range) is counted and not acted
on.  Angles in the East-North-Up body convention of the dbc."""

from __future__ import annotations

import math
from dataclasses import dataclass

import can

from covwire import can_db
from hil.world.world_quad import AttitudeCommand

ID_FC_ATT_CMD = can_db.frame_id("FC_ATT_CMD", "quadrotor_fc")
ID_FC_STATE_ATT = can_db.frame_id("FC_STATE_ATT", "quadrotor_fc")
ID_FC_STATE_RATE = can_db.frame_id("FC_STATE_RATE", "quadrotor_fc")
BATTERY_V = 11.1  # a 3-cell pack, as the Hummingbird flies


@dataclass
class FcCounters:
    commands: int = 0  # FC_ATT_CMD frames accepted
    armed_commands: int = 0
    bad: int = 0  # frames from the node that did not decode
    unknown: int = 0  # frames with another identifier
    states_sent: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


class FlightController:
    """One robot's flight-controller board."""

    def __init__(self, robot: int) -> None:
        self.robot = robot
        self.db = can_db.load("quadrotor_fc")
        self.cmd_msg = self.db.get_message_by_frame_id(ID_FC_ATT_CMD)
        self.att_msg = self.db.get_message_by_frame_id(ID_FC_STATE_ATT)
        self.rate_msg = self.db.get_message_by_frame_id(ID_FC_STATE_RATE)
        self.counters = FcCounters()
        self.seq = 0
        self.last_seq: int | None = None

    def command(self, msg: can.Message, t_s: float) -> AttitudeCommand | None:
        """The command a frame from the node carries, or None (counted)."""
        if msg.arbitration_id != ID_FC_ATT_CMD or msg.is_extended_id:
            self.counters.unknown += 1
            return None
        try:
            if len(msg.data) != self.cmd_msg.length:
                raise ValueError(f"length {len(msg.data)}")
            sig = can_db.decode(self.db, ID_FC_ATT_CMD, bytes(msg.data))
            self.cmd_msg.encode(sig, strict=True)  # every signal within its dbc range
        except Exception:  # cantools raises its own error types
            self.counters.bad += 1
            return None
        self.counters.commands += 1
        armed = int(sig["arm"]) == 1
        self.counters.armed_commands += int(armed)
        self.last_seq = int(sig["seq"])
        return AttitudeCommand(roll=float(sig["roll"]), pitch=float(sig["pitch"]),
                               yaw_rate=float(sig["yaw_rate"]), thrust=float(sig["thrust"]),
                               armed=armed, t_s=t_s)

    def state(self, cmd: AttitudeCommand | None, yaw: float) -> list[can.Message]:
        """FC_STATE_ATT and FC_STATE_RATE answering a command."""
        roll = cmd.roll if cmd is not None and cmd.armed else 0.0
        pitch = cmd.pitch if cmd is not None and cmd.armed else 0.0
        r = cmd.yaw_rate if cmd is not None and cmd.armed else 0.0
        y = math.remainder(yaw, 2 * math.pi)
        y = max(-3.14159, min(3.14159, y))
        att = self.att_msg.encode({"roll": roll, "pitch": pitch, "yaw": y,
                                   "seq": self.seq & 0xFF, "status": 0})
        rate = self.rate_msg.encode({"p": 0.0, "q": 0.0, "r": max(-32.768, min(32.767, r)),
                                     "battery": BATTERY_V})
        self.seq += 1
        self.counters.states_sent += 2
        return [can.Message(arbitration_id=ID_FC_STATE_ATT, data=att, is_extended_id=False),
                can.Message(arbitration_id=ID_FC_STATE_RATE, data=rate, is_extended_id=False)]
