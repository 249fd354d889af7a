"""Writes the seed corpora of the fuzz targets (valid traffic of every kind)
into a directory: ``make_seeds.py OUT`` makes OUT/{radio,can,can_stream,nmea}/."""

from __future__ import annotations

import struct
import sys
from pathlib import Path

import pynmea2

from covwire import can_db, can_stream, mavlink_dialect, ned, signing
from herd.tracks_write import nmea_sentences

KEY = bytes([0x42]) * 32


def radio_seeds() -> dict[str, bytes]:
    mod = mavlink_dialect.load()
    mav = mavlink_dialect.mavlink(255, 190)
    signed = mavlink_dialect.mavlink(255, 190)
    signing.enable(signed, KEY, timestamp=10**12)
    n, e = ned.en_to_ned(1.0, 1.2)
    pose = mod.MAVLink_att_pos_mocap_message(0, ned.quat_from_heading(0.4), n, e, 0.0)
    seeds = {
        "pose_tick": pose.pack(mav) + mod.MAVLink_system_time_message(0, 0).pack(mav)
        + mod.MAVLink_system_time_message(0, 500).pack(mav),
        "params": mod.MAVLink_param_request_list_message(1, 1).pack(mav)
        + mod.MAVLink_param_request_read_message(1, 1, b"COV_GAMMA", -1).pack(mav),
        "param_set": mod.MAVLink_param_set_message(1, 1, b"COV_ZETA", 0.2, 9).pack(signed),
        "arm": mod.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(signed),
        "target": mod.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, 1, 0xDF8, 1.0, 1.0, 0, 0, 0, 0, 0, 0, 0, 0, 0).pack(signed),
        "ahat": mavlink_dialect.mavlink(2, 1) and mod.MAVLink_covctl_ahat_message(
            3, 3, 9, [65536] * 16).pack(mavlink_dialect.mavlink(2, 1)),
        "timesync": mod.MAVLink_timesync_message(0, 12345).pack(mav),
        "unsigned_cmd": mod.MAVLink_command_long_message(1, 1, 245, 0, 1, 0, 0, 0, 0, 0, 0)
        .pack(mav),
    }
    seeds["all"] = b"".join(seeds.values()) + mod.MAVLink_system_time_message(0, 1000).pack(mav)
    return seeds


def can_records() -> dict[str, list[tuple[int, bytes]]]:
    db = can_db.swarmbot()

    def fr(name: str, **sig: float) -> tuple[int, bytes]:
        m = db.get_message_by_name(name)
        return m.frame_id, bytes(m.encode(sig))

    ahat = db.get_message_by_name("IR_AHAT_RX")
    ah = [
        (ahat.frame_id, bytes(ahat.encode(
            {"sender": 2, "epoch": 1, "index": k, "m_minus_1": 8, "reserved": 0,
             "value": 65536 + k}, scaling=False)))
        for k in range(9)
    ]
    return {
        "inputs": [
            fr("LIGHT_PHI", phi=3.0, seq=1, status=0),
            fr("IR_RANGE_BEARING", sender=2, range=0.4, bearing=0.5, seq=1, quality=100),
            fr("IR_RANGE_BEARING", sender=3, range=0.7, bearing=-2.0, seq=1, quality=100),
            fr("MOTOR_ODOM", left_speed=0.1, right_speed=0.12, seq=1, fault=0),
            *ah,
        ],
    }


def nmea_seeds() -> dict[str, bytes]:
    """The herd box's GPS traffic: GGA and RMC of fixes (pynmea2, as the
    herd logs are written), a sentence of another type, a no-fix GGA."""
    fixes = [nmea_sentences(1.7e9 + k, 32.6166 + 1e-5 * k, -106.75 - 2e-5 * k, 0.3, 45.0)
             for k in range(4)]
    lines = [s for f in fixes for s in f]
    other = [str(pynmea2.GSA("GP", "GSA", ("A", "3", "04", "05", "", "09", "12", "", "", "24", "",
                                           "", "", "", "2.5", "1.3", "2.1"))),
             str(pynmea2.GGA("GP", "GGA", ("123519", "", "", "", "", "0", "00", "99.99", "", "",
                                           "", "", "", "")))]
    crlf = "\r\n"
    return {"fixes": (crlf.join(lines) + crlf).encode(),
            "mixed": (crlf.join([lines[0], *other, lines[1]]) + crlf).encode(),
            "garbage": b"xx\x00$GPGGA,12" + (crlf.join(lines[2:]) + crlf).encode()}


def main(out: Path) -> None:
    for name, data in nmea_seeds().items():
        d = out / "nmea"
        d.mkdir(parents=True, exist_ok=True)
        (d / name).write_bytes(data)
    for name, data in radio_seeds().items():
        d = out / "radio"
        d.mkdir(parents=True, exist_ok=True)
        (d / name).write_bytes(data)
    for name, recs in can_records().items():
        d = out / "can"
        d.mkdir(parents=True, exist_ok=True)
        rec = b"".join(
            struct.pack("<BBB", i & 0xFF, (i >> 8) & 0x7F, len(b)) + b.ljust(8, b"\0")
            for i, b in recs
        )
        (d / name).write_bytes(rec * 4)
        d = out / "can_stream"
        d.mkdir(parents=True, exist_ok=True)
        stream = b"".join(can_stream.encode(i, b) for i, b in recs)
        (d / name).write_bytes(bytes([7]) + stream)
        (d / f"{name}_garbage").write_bytes(bytes([3]) + b"\xc5\x09junk" + stream[:5] + stream)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
