"""The HIL with the SwarmBot node's ARM7TDMI image: ``--target arm7tdmi``
runs every node as the ARMv4T build (firmware/targets/arm7tdmi, QEMU
versatilepb) on the radio ptys and CAN streams the host nodes get.

* Bit-exact: the same scenario and seed on host and on arm7tdmi give the
  same node outputs, message by message (the tlog byte for byte), the same
  final poses and a-hat, the same CAN log.
* Instructions per control step and the painted stack's high-water mark
  in summary.json, as for the Cortex-M3 image.
* A node program the target has no image of is an error naming it.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from hil.hil_run import HilResult, HilRun
from hil.lockstep import qemu_node
from hil.lockstep.qemu_node import BOARDS, TargetError
from hil.scenarios import scenario as scen
from tests.firmware.build_helpers import describe, make, require_tool
from tests.hil.test_hil_cm3 import tlog_messages
from tests.node.harness import build_node

STEPS = 6
ROBOTS = 4


def _run(target: str, out: Path) -> HilResult:
    if target == "host":
        binary = build_node("node-host")
    else:
        require_tool(qemu_node.QEMU)
        proc = make("node-arm7")
        assert proc.returncode == 0, describe(proc)
        binary = BOARDS["arm7tdmi"].images["swarmbot"]
    sc = replace(scen.load_coverage("swarmbot-sim16"), n_robots=ROBOTS)
    return HilRun(sc, out, seed=1, steps=STEPS, binary=binary, progress=False, udp=None,
                  target=target).run()


@pytest.fixture(scope="module")
def pair(tmp_path_factory: pytest.TempPathFactory) -> dict[str, HilResult]:
    base = tmp_path_factory.mktemp("arm7")
    return {t: _run(t, base / t) for t in ("host", "arm7tdmi")}


def test_host_and_arm7tdmi_nodes_give_the_same_run(pair: dict[str, HilResult]) -> None:
    host, arm7 = pair["host"], pair["arm7tdmi"]
    assert host.exit_code == 0 and arm7.exit_code == 0, arm7.summary["nodes"]["crashes"]
    assert arm7.summary["reference_check"]["passed"] and arm7.summary["target"] == "arm7tdmi"
    a, b = tlog_messages(host.out / "mavlink.tlog"), tlog_messages(arm7.out / "mavlink.tlog")
    assert sum(1 for x in a if x[2] == "COVCTL_STEP") == ROBOTS * STEPS
    assert a == b
    assert (host.out / "mavlink.tlog").read_bytes() == (arm7.out / "mavlink.tlog").read_bytes()
    assert [r["final_a_hat"] for r in host.summary["robots"]] == \
        [r["final_a_hat"] for r in arm7.summary["robots"]]
    asc = [(r.out / "can.asc").read_text().splitlines()[1:] for r in (host, arm7)]
    assert asc[0] == asc[1]


def test_arm7tdmi_counts_and_stack_in_the_summary(pair: dict[str, HilResult]) -> None:
    s = pair["arm7tdmi"].summary["nodes"]
    ins, st = s["instructions_per_step"], s["stack"]
    assert ins["board_hz"] == 40_000_000 and ins["overruns"] == []
    assert [p["robot"] for p in ins["per_node"]] == list(range(1, ROBOTS + 1))
    # Thumb-1 without a divide instruction: more than the Cortex-M3's step
    # (~128,000 for the Algorithm 1 step alone), less than the period
    assert all(150_000 < p["min"] <= p["max"] < 20_000_000 for p in ins["per_node"])
    assert st["region_bytes"] == 1536
    assert all(256 < p["high_water_bytes"] < 1536 for p in st["per_node"])


def test_an_image_without_its_storage_region_is_refused(tmp_path: Path) -> None:
    from hil.lockstep.supervisor import Supervisor

    bogus = tmp_path / "swarmbot.elf"  # not an image at all
    bogus.write_bytes(b"\x7fELF" + bytes(60))
    with pytest.raises(TargetError, match="no storage region in this arm7tdmi node image"):
        Supervisor(tmp_path / "run", binary=bogus, target="arm7tdmi")


def test_a_program_without_an_image_for_the_target_is_named() -> None:
    with pytest.raises(TargetError, match="no image of the 'quad' node program"):
        qemu_node.board_image("arm7tdmi", "quad")
    with pytest.raises(TargetError, match="no board target 'avr'"):
        qemu_node.board_image("avr", "swarmbot")
