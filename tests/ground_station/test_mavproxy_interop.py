"""MAVProxy on the HIL's telemetry endpoint sees every robot as a vehicle of
its own system id, and the harness (with a ground-station key) as system
250: the interoperability the console's issue asks for, in CI.  The run is
paced at half real time: MAVProxy (Python) reads slower than the harness
writes, and a full socket buffer drops the tail of a tick's burst."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

from covwire import signing
from tests.ground_station.conftest import REPO, free_udp_port, poll_until, udp_bound, wait_until

N_ROBOTS = 16  # swarmbot-sim16
HARNESS_SYSID = 250



def test_mavproxy_sees_each_robot_and_the_harness_as_its_own_vehicle(tmp_path: Path) -> None:
    exe = Path(sys.executable).parent / "mavproxy.py"
    assert exe.is_file(), "mavproxy.py missing from the venv (the Makefile installs MAVPROXY)"
    key = tmp_path / "gcs.key"
    signing.write_key_file(key)
    port = free_udp_port()
    env = {**os.environ, "MAVLINK20": "1"}
    out = (tmp_path / "mavproxy.txt").open("w")
    mp = subprocess.Popen([str(exe), "--dialect", "covctl",  # installed by `make venv`
                           "--master", f"udpin:127.0.0.1:{port}", "--non-interactive",
                           "--state-basedir", str(tmp_path), "--default-modules", "link",
                           "--logfile", str(tmp_path / "mavproxy.tlog")],
                          cwd=tmp_path, stdout=out, stderr=subprocess.STDOUT, env=env,
                          stdin=subprocess.DEVNULL)
    try:
        wait_until(lambda: udp_bound(port), 20.0, f"MAVProxy bound to udp port {port}")
        hil = subprocess.run([sys.executable, "-m", "hil.hil_run", "--steps", "8", "--seed", "3",
                              "--out", str(tmp_path / "run"), "--udp", f"127.0.0.1:{port}",
                              "--gcs-key", str(key), "--pace", "0.5", "--no-progress"],
                             cwd=REPO, env=env, capture_output=True, text=True, timeout=240)
        assert hil.returncode == 0, hil.stdout + hil.stderr
        want = {*range(1, N_ROBOTS + 1), HARNESS_SYSID}

        def all_detected() -> bool:
            out.flush()
            text = (tmp_path / "mavproxy.txt").read_text()
            return {int(s) for s in re.findall(r"Detected vehicle (\d+):\d+", text)} >= want

        # MAVProxy works through what it has received: until it names every
        # system (what is asserted below says which are missing if not)
        poll_until(all_detected, 20.0)
    finally:
        mp.terminate()
        try:
            mp.wait(timeout=10)
        except subprocess.TimeoutExpired:
            mp.kill()
        out.close()
    text = (tmp_path / "mavproxy.txt").read_text()
    detected = {int(s) for s in re.findall(r"Detected vehicle (\d+):\d+", text)}
    assert detected == want, f"MAVProxy detected {sorted(detected)}, expected {sorted(want)}:\n" \
                             + text[-2000:]
