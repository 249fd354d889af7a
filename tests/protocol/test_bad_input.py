"""Bad input on every link: the node resynchronises, counts, never acts on
a corrupt frame and never crashes (the node runs under ASan and UBSan)."""

from __future__ import annotations

import random
from typing import Any

from covwire import can_stream, ned
from hil.problem.qformat import FX_ONE
from tests.node.harness import Node


def stats(n: Node, t_ms: int) -> tuple[Any, Any]:
    t = n.tick(t_ms)
    return t.of("COVCTL_STEP")[0], t.of("COVCTL_LINK_STATS")[-1]


def good_inputs(n: Node, x: float = 1.0, y: float = 1.0) -> None:
    n.pose(x, y, 0.0)
    n.phi(1.0)


def test_radio_garbage_crc_length_and_resync() -> None:
    with Node(3) as n:
        n.wait_for("STATUSTEXT")
        good_inputs(n)
        st, ls = stats(n, 0)
        assert (st.pos_x, ls.radio_bad_crc) == (FX_ONE, 0)
        mod = n.mod
        q = ned.quat_from_heading(0.0)
        pose = bytearray(mod.MAVLink_att_pos_mocap_message(0, q, 1.5, 2.0, 0.0).pack(n.mav))
        pose[14] ^= 0x40  # a flipped payload bit: bad CRC, must not be used
        rng = random.Random(5)
        garbage = bytes(rng.randrange(256) for _ in range(3000))
        n.write_radio(garbage + bytes(pose) + b"\xfd\xff\x00" + b"\xfe\x09")
        # a good frame right after a fake frame start: found by rescanning
        n.pose(0.5, 0.25, 0.0)
        n.phi(1.0)
        st, ls = stats(n, 1000)
        assert ls.radio_bad_crc >= 1
        assert (st.pos_x, st.pos_y) == (round(0.5 * FX_ONE), round(0.25 * FX_ONE))
        # truncated frame, then a valid one
        n.write_radio(bytes(pose[:20]))
        n.pose(0.75, 0.5, 0.0)
        n.phi(1.0)
        st, _ = stats(n, 2000)
        assert st.pos_x == round(0.75 * FX_ONE)
        # CRC-valid messages with fields out of bounds: counted, never used: the
        # last good pose (received before tick 2000) ages out and no step runs
        before = ls.radio_bad_field
        n.send(mod.MAVLink_att_pos_mocap_message(0, q, float("nan"), 1.0, 0.0))
        n.send(mod.MAVLink_att_pos_mocap_message(0, q, 1e9, 1.0, 0.0))
        n.send(mod.MAVLink_att_pos_mocap_message(0, [0.0, 0.0, 0.0, 0.0], 1.0, 1.0, 0.0))
        n.send(mod.MAVLink_system_time_message(0, 1000))  # time running backwards
        n.phi(1.0)
        t = n.tick(3000)
        assert not t.of("COVCTL_STEP")
        ls = t.of("COVCTL_LINK_STATS")[-1]
        assert ls.radio_bad_field >= before + 4
        assert st.bad_radio >= 1


def test_can_garbage_bad_frames_and_fields() -> None:
    with Node(3) as n:
        n.wait_for("STATUSTEXT")
        good_inputs(n)
        db = n.db
        rb = db.get_message_by_name("IR_RANGE_BEARING")
        good = can_stream.encode(rb.frame_id, rb.encode(
            {"sender": 4, "range": 0.3, "bearing": 0.0, "seq": 0, "quality": 9}))
        bad_crc = bytearray(good)
        bad_crc[8] ^= 1
        n.can_raw(b"\xc5\x0f\x00garbage\xc5" + bytes(bad_crc) + b"\xc5\x08" + good)
        # fields out of bounds: sender 0, own id, quality 0, wrong length, index >= m
        for sender, quality in ((0, 5), (3, 5), (8, 0)):
            raw = rb.encode({"sender": sender, "range": 0.3, "bearing": 0.1, "seq": 0,
                             "quality": quality}, strict=False)
            n.can_raw(can_stream.encode(rb.frame_id, raw))
        n.can_raw(can_stream.encode(rb.frame_id, b"\x05\x01"))
        ah = db.get_message_by_name("IR_AHAT_RX")
        raw = ah.encode({"sender": 5, "epoch": 0, "index": 12, "m_minus_1": 8, "reserved": 0,
                         "value": 1.0}, strict=False)
        n.can_raw(can_stream.encode(ah.frame_id, raw))
        n.can_raw(can_stream.encode(0x7AB, b"\x00"))
        st, ls = stats(n, 0)
        assert ls.can_bad_frame >= 2 and ls.can_bad_field >= 5 and ls.can_unknown >= 1
        assert st.n_nb == 1  # only the good IR frame made a neighbour
        rng = random.Random(9)
        n.can_raw(bytes(rng.randrange(256) for _ in range(5000)))
        n.phi(1.0)
        n.pose(1.0, 1.0, 0.0)
        st, _ = stats(n, 1000)
        assert st.rc == 0
        n.check_alive()
