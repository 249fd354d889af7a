"""A small C program around the generated CAN code (cantools
generate_c_source): unpack then pack every frame given on stdin."""

from __future__ import annotations

import random
import subprocess

from covwire import can_db
from tests.firmware.build_helpers import BUILD, REPO, compile_program, describe, make


def _program(db_name: str) -> str:
    db = can_db.load(db_name)
    cases = []
    for m in db.messages:
        s = f"{db_name}_{m.name.lower()}"
        cases.append(
            f"        case {m.frame_id}U: {{ struct {s}_t v; "
            f"if ({s}_unpack(&v, d, n) != 0) return 1; "
            f"r = {s}_pack(o, &v, sizeof o); break; }}"
        )
    body = "\n".join(cases)
    return f"""#include <stdio.h>
#include <stdint.h>
#include "{db_name}.h"
int main(void) {{
    unsigned id, n, k;
    while (scanf("%x %u", &id, &n) == 2) {{
        uint8_t d[8] = {{0}}, o[8] = {{0}};
        int r = -1;
        for (k = 0; k < n && k < 8; k++) {{
            unsigned b;
            if (scanf("%x", &b) != 1) return 1;
            d[k] = (uint8_t)b;
        }}
        switch (id) {{
{body}
        default: return 1;
        }}
        printf("%x %d", id, r);
        for (k = 0; r > 0 && k < (unsigned)r; k++) printf(" %02x", o[k]);
        printf("\\n");
    }}
    return 0;
}}
"""


def roundtrip_frames(db_name: str, per_message: int = 50) -> None:
    proc = make("protocol-can")
    assert proc.returncode == 0, describe(proc)
    src = BUILD / "test" / f"can_rt_{db_name}.c"
    src.parent.mkdir(parents=True, exist_ok=True)
    src.write_text(_program(db_name))
    exe = compile_program(
        f"can_rt_{db_name}",
        [src, BUILD / "gen" / "can" / f"{db_name}.c"],
        extra_flags=[f"-I{BUILD / 'gen' / 'can'}", "-fsanitize=address,undefined"],
    )
    db = can_db.load(db_name)
    rng = random.Random(1)
    lines: list[str] = []
    sent: list[tuple[int, dict[str, int]]] = []
    for m in db.messages:
        for _ in range(per_message):
            vals: dict[str, int] = {}
            for sig in m.signals:
                if sig.minimum is None or sig.maximum is None:
                    lo = hi = 0  # reserved
                else:
                    lo = round((sig.minimum - sig.offset) / sig.scale)
                    hi = round((sig.maximum - sig.offset) / sig.scale)
                vals[sig.name] = rng.randint(int(lo), int(hi))
            data = m.encode(vals, scaling=False)
            sent.append((m.frame_id, vals))
            lines.append(f"{m.frame_id:x} {len(data)} " + " ".join(f"{b:02x}" for b in data))
    out = subprocess.run([str(exe)], input="\n".join(lines) + "\n", capture_output=True,
                         text=True, cwd=REPO, check=False, timeout=60)
    assert out.returncode == 0, out.stderr
    rows = out.stdout.split("\n")
    for (fid, vals), row in zip(sent, rows, strict=False):
        parts = row.split()
        assert int(parts[0], 16) == fid and int(parts[1]) == db.get_message_by_frame_id(fid).length
        back = can_db.decode(db, fid, bytes(int(b, 16) for b in parts[2:]), scaling=False)
        assert back == vals, (fid, vals, back)
