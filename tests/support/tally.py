"""How many cases a comparison actually compared, and why it left others out.

A loop over cases that may skip some (a case the generator could not build,
a knife-edge decision taken differently by two correct implementations)
counts both, and ends with ``Tally.check``: at least ``min_compared`` cases
compared and the skipped ones at most ``max_skipped_share`` of all seen, so
that a change which makes every case skip fails instead of passing vacuously.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field


@dataclass
class Tally:
    compared: int = 0
    skipped: Counter[str] = field(default_factory=Counter)

    def compare(self) -> None:
        self.compared += 1

    def skip(self, why: str) -> None:
        self.skipped[why] += 1

    @property
    def seen(self) -> int:
        return self.compared + sum(self.skipped.values())

    def check(self, min_compared: int, max_skipped_share: float) -> None:
        """Raise AssertionError unless enough cases were compared and few
        enough skipped; the message names the counts."""
        what = f"compared {self.compared} of {self.seen}, skipped {dict(self.skipped)}"
        assert self.compared >= min_compared, f"{what}: fewer than {min_compared} compared"
        worst = max(self.skipped.values(), default=0)
        assert worst <= max_skipped_share * self.seen, (
            f"{what}: more than {max_skipped_share:.0%} skipped for one reason")


def check_shadow_counts(summary: dict[str, object], min_steps: int,
                        ambiguous_share: float = 0.05) -> None:
    """A HIL run's shadow check looked at every step the nodes reported (the
    sum of the robots' ``steps``, at least ``min_steps``) and none failed.
    SwarmBot runs: each step compared or, for a Voronoi edge within rounding
    of the 1 mm threshold decided differently, counted ambiguous and not
    compared; quad-rotor runs: each compared, those that matched only with a
    knife-edge sample flipped counted ambiguous.  Ambiguous steps at most
    ``ambiguous_share`` of all; none incomplete, out of domain or failed."""
    rc = summary["reference_check"]
    robots = summary["robots"]
    assert isinstance(rc, dict) and isinstance(robots, list)
    total = sum(int(r["steps"]) for r in robots)
    voronoi = int(rc.get("ambiguous_voronoi_steps", 0))  # not compared
    amb = voronoi + int(rc.get("ambiguous_steps", 0))  # compared
    bad = {k: rc[k] for k in ("failures", "incomplete_telemetry_steps", "out_of_domain_steps",
                              "failed_steps_rc") if rc.get(k, 0)}
    what = f"{rc['steps_compared']} compared, {amb} ambiguous, of {total} reported {bad}"
    assert total >= min_steps, f"{what}: fewer than {min_steps} steps reported"
    assert not bad, what
    assert rc["steps_compared"] + voronoi == total, what
    assert amb <= ambiguous_share * total, f"{what}: more than {ambiguous_share:.0%} ambiguous"
