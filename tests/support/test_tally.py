"""The count checks fail on the vacuous runs they exist to catch."""

from __future__ import annotations

import pytest

from tests.support.tally import Tally, check_shadow_counts


def _tally(compared: int, skipped: int) -> Tally:
    t = Tally()
    for _ in range(compared):
        t.compare()
    for _ in range(skipped):
        t.skip("ambiguous")
    return t


def test_enough_compared_and_few_skipped_passes() -> None:
    _tally(95, 5).check(90, 0.05)


@pytest.mark.parametrize(("compared", "skipped", "message"), [
    (0, 100, "fewer than 90 compared"),       # every case skipped
    (89, 0, "fewer than 90 compared"),
    (100, 6, "more than 5% skipped"),
])
def test_vacuous_or_mostly_skipped_fails(compared: int, skipped: int, message: str) -> None:
    with pytest.raises(AssertionError, match=message):
        _tally(compared, skipped).check(90, 0.05)


def _summary(compared: int, ambiguous: int, steps: int) -> dict[str, object]:
    return {"robots": [{"steps": steps}, {"steps": steps}],
            "reference_check": {"steps_compared": compared, "ambiguous_voronoi_steps": ambiguous,
                                "incomplete_telemetry_steps": 0, "failures": 0}}


def test_shadow_counts() -> None:
    check_shadow_counts(_summary(200, 0, 100), 200)
    check_shadow_counts(_summary(190, 10, 100), 200)
    with pytest.raises(AssertionError, match="more than 5% ambiguous"):
        check_shadow_counts(_summary(189, 11, 100), 200)  # steps_compared + ambiguous == N
    with pytest.raises(AssertionError, match="0 compared"):
        check_shadow_counts(_summary(0, 0, 100), 200)  # nothing looked at
    with pytest.raises(AssertionError, match="fewer than 300 steps"):
        check_shadow_counts(_summary(200, 0, 100), 300)
