"""The herd box's recursive least squares on ARM7TDMI (``make bench``):
instructions per ``herd_rls_update`` and the share of a 60 MHz LPC2148 at
one update per 1 Hz GPS fix.

The measurement is tests/firmware/test_arm7tdmi_run.py's: the cases image
(bench/arm7/herd_cases.c in it) under ``qemu-system-arm -M versatilepb
-cpu ti925t -icount shift=0``, every update timed on the SP804 timer
(1000 instructions a tick), its outputs compared with the host build's.
This runs that test and prints the table it writes
(build/reports/herd_rls_arm7.json).
"""

from __future__ import annotations

import json
import subprocess
import sys

from tools.bench_camera import table
from tools.bench_common import BUILD, REPO

REPORT = BUILD / "reports" / "herd_rls_arm7.json"
TEST = ("tests/firmware/test_arm7tdmi_run.py::"
        "test_herd_rls_on_arm7tdmi_equals_the_host_and_fits_the_gps_rate")


def main() -> int:
    REPORT.unlink(missing_ok=True)
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", TEST],
                          cwd=REPO, capture_output=True, text=True, timeout=900, check=False)
    print("## Herd box: Algorithm 4 on ARM7TDMI (QEMU versatilepb / ti925t)\n")
    if proc.returncode != 0 or not REPORT.exists():
        print(f"not measured: {TEST} failed\n\n```\n{proc.stdout[-3000:]}\n```\n")
        return 1
    data = json.loads(REPORT.read_text())
    rows = []
    for case, v in data.items():
        m, n, p = (int(x[1:]) for x in case.split("_"))
        rows.append([str(m), str(n), str(p), f"{v['instructions_per_update']:,}",
                     f"{v['max']:,}", f"{100 * v['share_of_60MHz_at_1Hz']:.1f} %"])
    print(table(["animals m", "Gaussians n", "parameters p", "instructions / update",
                 "max", "share of 60 MHz at 1 Hz"], rows))
    print("\nThumb (-mcpu=arm7tdmi -mthumb -Os) instructions per herd_rls_update, mean of 12 "
          "updates; the share counts one instruction per cycle (a lower bound: loads, "
          "multiplies and branches take more on an ARM7TDMI).  Every update's state equals "
          "the host build's.\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
