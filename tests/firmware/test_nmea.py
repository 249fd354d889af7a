"""The NMEA 0183 decoder (covctl/nmea.h) against sentences written by
pynmea2: thousands of random GGA and RMC fixes decoded to exactly the
integers the header's rounding gives (computed here from the sentence's
digits, independently of the C), and every kind of bad input counted under
its kind and never returned as a fix.  The decoder runs in
tests/firmware/nmea_driver.c, built with AddressSanitizer and UBSan."""

from __future__ import annotations

import functools
import random
import re
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pynmea2
import pytest

from tests.firmware.build_helpers import FIRMWARE, FIRMWARE_SRC, TESTS_FIRMWARE, compile_program
from tools.cflags import warn_core

HEADER = FIRMWARE / "include" / "covctl" / "nmea.h"
TALKERS = ("GP", "GL", "GA", "GB", "GN", "BD", "GQ", "GI")
N_FIXES = 3000


def _kinds() -> dict[str, int]:
    """enum nmea_count's names and values, read from the header."""
    body = re.search(r"enum nmea_count \{(.*?)\};", HEADER.read_text(), re.S)
    assert body is not None
    names = re.findall(r"^\s*NMEA_(\w+)", body.group(1), re.M)
    assert names[0] == "FIX_GGA" and names[-1] == "N_COUNTS"
    return {n: k for k, n in enumerate(names[:-1])}


KINDS = _kinds()
MAX_SENTENCE = int(re.search(r"#define NMEA_MAX_SENTENCE (\d+)U", HEADER.read_text())[1])  # type: ignore[index]


@functools.cache
def _driver() -> Path:
    return compile_program(
        "nmea_driver", [TESTS_FIRMWARE / "nmea_driver.c", FIRMWARE_SRC / "nmea.c"],
        cflags=(*warn_core(), "-O1", "-g"),
        extra_flags=("-fsanitize=address,undefined", "-fno-sanitize-recover=all"))


@dataclass(frozen=True)
class Decoded:
    fixes: list[tuple[int, ...] | tuple[int | str, ...]]
    counts: dict[str, int]


def decode(data: bytes) -> Decoded:
    p = subprocess.run([str(_driver())], input=data, capture_output=True, timeout=60, check=False)
    assert p.returncode == 0, p.stderr.decode(errors="replace")
    fixes: list[tuple[int | str, ...]] = []
    counts: dict[str, int] = {}
    names = {v: k for k, v in KINDS.items()}
    for ln in p.stdout.decode().splitlines():
        f = ln.split()
        if f[0] == "fix":
            fixes.append((int(f[1]), f[2], *map(int, f[3:])))
        else:
            counts[names[int(f[1])]] = int(f[2])
    return Decoded(fixes, counts)  # type: ignore[arg-type]


# ------------------------------------------------------- the expectation
def ndeg(field: str, hemi: str, degdig: int) -> int:
    """The header's rule: deg 1e9 + round-half-up(minutes in 1e-9 min / 60),
    then the hemisphere's sign."""
    deg = int(field[:degdig])
    mm, frac = field[degdig:].split(".")
    m9 = int(mm) * 10 ** 9 + int(frac) * 10 ** (9 - len(frac))
    v = deg * 10 ** 9 + (m9 + 30) // 60
    return -v if hemi in "SW" else v


def tod_ms(field: str) -> int:
    hh, mm, ss = int(field[:2]), int(field[2:4]), int(field[4:6])
    frac = field[7:] if len(field) > 6 else ""
    return ((hh * 60 + mm) * 60 + ss) * 1000 + (int(frac) * 10 ** (3 - len(frac)) if frac else 0)


def _angle(rng: random.Random, degdig: int, maxdeg: int) -> str:
    nf = rng.randint(1, 9)
    deg = rng.randint(0, maxdeg - 1) if rng.random() > 0.01 else maxdeg
    if deg == maxdeg:
        return f"{deg:0{degdig}d}00." + "0" * nf
    mm = rng.randint(0, 59)
    return f"{deg:0{degdig}d}{mm:02d}.{rng.randrange(10 ** nf):0{nf}d}"


def _time(rng: random.Random) -> str:
    s = f"{rng.randint(0, 23):02d}{rng.randint(0, 59):02d}{rng.randint(0, 59):02d}"
    nf = rng.randint(0, 3)
    return s + (f".{rng.randrange(10 ** nf):0{nf}d}" if nf else "")


def random_fix(rng: random.Random) -> tuple[list[str], list[tuple[int | str, ...]]]:
    """A GGA and an RMC of one random fix (pynmea2 writes them) and the
    fixes the decoder must return."""
    talker = rng.choice(TALKERS)
    t = _time(rng)
    la, lo = _angle(rng, 2, 90), _angle(rng, 3, 180)
    la_h, lo_h = rng.choice("NS"), rng.choice("EW")
    q = rng.randint(1, 8)
    sats = rng.choice(["", f"{rng.randint(0, 24):02d}", str(rng.randint(0, 9))])
    hd_i, hd_nf = rng.randint(0, 999), rng.randint(0, 2)
    hd_f = f".{rng.randrange(10 ** hd_nf):0{hd_nf}d}" if hd_nf else ""
    hdop = rng.choice(["", f"{hd_i}{hd_f}"])
    day, month, year = rng.randint(1, 31), rng.randint(1, 12), rng.randint(0, 99)
    date = f"{day:02d}{month:02d}{year:02d}"
    gga = pynmea2.GGA(talker, "GGA", (t, la, la_h, lo, lo_h, str(q), sats, hdop, "1260.0", "M",
                                      "-25.0", "M", "", ""))
    rmc_fields = [t, "A", la, la_h, lo, lo_h, "0.58", "123.4", date, "", ""]
    if rng.random() < 0.5:
        rmc_fields.append(rng.choice("ADEFMPRS"))
    rmc = pynmea2.RMC(talker, "RMC", tuple(rmc_fields))
    lat, lon = ndeg(la, la_h, 2), ndeg(lo, lo_h, 3)
    if hdop:
        i, _, f = hdop.partition(".")
        hd = int(i) * 100 + (int(f) * 10 ** (2 - len(f)) if f else 0)
    else:
        hd = 0xFFFFFFFF
    exp = [(1, talker, lat, lon, tod_ms(t), q, int(sats) if sats else 255, hd, 0, 0, 0),
           (2, talker, lat, lon, tod_ms(t), 1, 255, 0xFFFFFFFF, day, month, year)]
    # pynmea2's own reading of the same sentence, as floats
    g = pynmea2.parse(str(gga), check=True)
    assert abs(g.latitude - lat * 1e-9) < 1e-9 and abs(g.longitude - lon * 1e-9) < 1e-9
    return [str(gga), str(rmc)], exp


def test_random_fixes_decode_exactly() -> None:
    rng = random.Random(13)
    stream: list[str] = []
    expected: list[tuple[int | str, ...]] = []
    for _ in range(N_FIXES):
        s, e = random_fix(rng)
        stream += s
        expected += e
    longest = max(len(s) for s in stream)
    assert longest <= MAX_SENTENCE
    d = decode(("\r\n".join(stream) + "\r\n").encode())
    assert len(d.fixes) == len(expected)
    for k, (got, want) in enumerate(zip(d.fixes, expected, strict=True)):
        assert got == want, (k, stream[k], got, want)
    assert d.counts["FIX_GGA"] == d.counts["FIX_RMC"] == N_FIXES
    assert sum(d.counts.values()) == 2 * N_FIXES, d.counts


def test_rounding_half_up_and_the_hemisphere_sign() -> None:
    def one(lat: str, hemi: str) -> int:
        s = str(pynmea2.GGA("GP", "GGA", ("000000", lat, hemi, "00000.0", "E", "1", "", "", "",
                                          "", "", "", "", "")))
        fx = decode((s + "\r\n").encode()).fixes
        assert len(fx) == 1, s
        return int(fx[0][2])
    # 29 and 30 1e-9 minute: 0.483 and 0.5 nanodegree
    assert one("0000.000000029", "N") == 0
    assert one("0000.000000030", "N") == 1
    assert one("0000.000000030", "S") == -1
    assert one("0000.000000089", "N") == 1 and one("0000.000000090", "N") == 2
    assert one("9000.000000000", "S") == -90 * 10 ** 9
    assert one("4807.038", "N") == 48 * 10 ** 9 + 117300000


def _sentence(body: str) -> str:
    return f"${body}*{_sum(body):02X}"


def _sum(body: str) -> int:
    x = 0
    for ch in body.encode("latin-1"):
        x ^= ch
    return x


GOOD = "GPGGA,123519.00,4807.0380000,N,01131.0000000,E,1,08,0.9,545.4,M,46.9,M,,"
GGA = GOOD.split(",")
GOOD_RMC = "GPRMC,123519.00,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W,A"
RMC = GOOD_RMC.split(",")


def _gga(**over: str) -> str:
    f = list(GGA)
    names = {"time": 1, "lat": 2, "ns": 3, "lon": 4, "ew": 5, "q": 6, "sats": 7, "hdop": 8}
    for k, v in over.items():
        f[names[k]] = v
    return _sentence(",".join(f))


def _rmc(**over: str) -> str:
    f = list(RMC)
    names = {"time": 1, "status": 2, "lat": 3, "lon": 5, "date": 9, "mode": 12}
    for k, v in over.items():
        f[names[k]] = v
    return _sentence(",".join(f))


def L(sentence: str) -> bytes:  # noqa: N802  (one line of the table below)
    return (sentence + "\r\n").encode()


good = _sentence(GOOD)
BAD: dict[str, tuple[str, bytes]] = {
    "checksum wrong": ("BAD_CHECKSUM", (good[:-2] + f"{(_sum(GOOD) ^ 1):02X}\r\n").encode()),
    "checksum not hex": ("BAD_CHECKSUM", (good[:-2] + "G1\r\n").encode()),
    "checksum one digit": ("BAD_CHECKSUM", (good[:-1] + "\r\n").encode()),
    "no checksum": ("NO_CHECKSUM", f"${GOOD}\r\n".encode()),
    "overlong": ("OVERLONG", L(_sentence(GOOD + "0" * (MAX_SENTENCE - len(GOOD) - 3)))),
    "control byte": ("BAD_CHAR", (good[:10] + "\x01" + good[10:] + "\r\n").encode()),
    "high byte": ("BAD_CHAR", good[:10].encode() + b"\xb0" + good[10:].encode() + b"\r\n"),
    "truncated by '$'": ("TRUNCATED", b"$GPGGA,1235"),
    "address 4 chars": ("BAD_ADDRESS", L(_sentence("GPGG," + ",".join(GGA[1:])))),
    "address lower case": ("BAD_ADDRESS", L(_sentence("gpgga," + ",".join(GGA[1:])))),
    "talker XX": ("UNKNOWN_TALKER", L(_sentence("XXGGA," + ",".join(GGA[1:])))),
    "proprietary": ("UNKNOWN_TALKER", L(_sentence("PGRME,15.0,M,45.0,M,25.0,M"))),
    "GSA": ("OTHER_TYPE", L(_sentence("GPGSA,A,3,04,05,,09,12,,,24,,,,,2.5,1.3,2.1"))),
    "VTG": ("OTHER_TYPE", L(_sentence("GNVTG,054.7,T,034.4,M,005.5,N,010.2,K"))),
    "GGA time empty": ("MISSING_FIELD", L(_gga(time=""))),
    "GGA lat empty": ("MISSING_FIELD", L(_gga(lat=""))),
    "GGA hemisphere empty": ("MISSING_FIELD", L(_gga(ew=""))),
    "GGA quality empty": ("MISSING_FIELD", L(_gga(q=""))),
    "GGA cut short": ("MISSING_FIELD", L(_sentence(",".join(GGA[:6])))),
    "RMC status empty": ("MISSING_FIELD", L(_rmc(status=""))),
    "RMC date empty": ("MISSING_FIELD", L(_rmc(date=""))),
    "RMC cut short": ("MISSING_FIELD", L(_sentence(",".join(RMC[:9])))),
    "time letter": ("GARBLED_FIELD", L(_gga(time="12a519"))),
    "time 4 decimals": ("GARBLED_FIELD", L(_gga(time="123519.0001"))),
    "time 5 digits": ("GARBLED_FIELD", L(_gga(time="12351"))),
    "lat letter O": ("GARBLED_FIELD", L(_gga(lat="48O7.038"))),
    "lat no point": ("GARBLED_FIELD", L(_gga(lat="4807038"))),
    "lat 3 degree digits": ("GARBLED_FIELD", L(_gga(lat="04807.038"))),
    "lat 10 decimals": ("GARBLED_FIELD", L(_gga(lat="4807.0380000001"))),
    "lat sign": ("GARBLED_FIELD", L(_gga(lat="-4807.038"))),
    "hemisphere X": ("GARBLED_FIELD", L(_gga(ns="X"))),
    "quality letter": ("GARBLED_FIELD", L(_gga(q="x"))),
    "sats 3 digits": ("GARBLED_FIELD", L(_gga(sats="123"))),
    "hdop 3 decimals": ("GARBLED_FIELD", L(_gga(hdop="1.234"))),
    "hdop letters": ("GARBLED_FIELD", L(_gga(hdop="abc"))),
    "RMC status Q": ("GARBLED_FIELD", L(_rmc(status="Q"))),
    "RMC date 7 digits": ("GARBLED_FIELD", L(_rmc(date="2303944"))),
    "RMC mode 2 chars": ("GARBLED_FIELD", L(_rmc(mode="AA"))),
    "minutes 60": ("OUT_OF_RANGE", L(_gga(lat="4860.000"))),
    "lat 91": ("OUT_OF_RANGE", L(_gga(lat="9100.000"))),
    "lat past 90": ("OUT_OF_RANGE", L(_gga(lat="9000.0001"))),
    "lon 181": ("OUT_OF_RANGE", L(_gga(lon="18100.000"))),
    "hour 24": ("OUT_OF_RANGE", L(_gga(time="240000"))),
    "minute 60": ("OUT_OF_RANGE", L(_gga(time="126000"))),
    "second 60": ("OUT_OF_RANGE", L(_gga(time="123560"))),
    "day 0": ("OUT_OF_RANGE", L(_rmc(date="000394"))),
    "day 32": ("OUT_OF_RANGE", L(_rmc(date="320394"))),
    "month 13": ("OUT_OF_RANGE", L(_rmc(date="231394"))),
    "GGA quality 0": ("NO_FIX", L(_sentence("GPGGA,123519,,,,,0,00,99.99,,,,,,"))),
    "RMC status V": ("NO_FIX", L(_rmc(status="V"))),
    "RMC mode N": ("NO_FIX", L(_rmc(mode="N"))),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_input_counted_by_kind_never_a_fix(name: str) -> None:
    kind, data = BAD[name]
    d = decode(data + (good + "\r\n").encode())
    # the good sentence after it still decodes (the decoder recovered)
    assert len(d.fixes) == 1 and d.fixes[0][4] == tod_ms("123519.00"), (name, d.fixes)
    nonzero = {k: v for k, v in d.counts.items() if v}
    assert nonzero == {kind: 1, "FIX_GGA": 1}, (name, nonzero)


def test_every_kind_is_exercised() -> None:
    kinds = {k for k, _ in BAD.values()} | {"FIX_GGA", "FIX_RMC", "STRAY"}
    assert kinds == set(KINDS), set(KINDS) - kinds


def test_longest_sentence_accepted() -> None:
    s = _sentence(GOOD + "0" * (MAX_SENTENCE - len(GOOD) - 4))
    assert len(s) == MAX_SENTENCE
    assert len(decode(L(s)).fixes) == 1


def test_stray_bytes_counted_one_each_and_crlf_ignored() -> None:
    d = decode(b"\r\n\r\nabc\n" + (good + "\r\n").encode() + b"\n\n" + L(_rmc()))
    assert [f[0] for f in d.fixes] == [1, 2]
    assert {k: v for k, v in d.counts.items() if v} == {"STRAY": 3, "FIX_GGA": 1, "FIX_RMC": 1}


def test_checksum_lower_case_and_no_crlf_between_sentences() -> None:
    s = good[:-2] + good[-2:].lower()
    d = decode((s + good + good + "\r\n").encode())
    assert len(d.fixes) == 3 and d.counts["FIX_GGA"] == 3
