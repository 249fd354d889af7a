"""The float64 references of Algorithms 1 and 2, written from the thesis:
what the firmware cores are checked against (shadow checks, equivalence
tests)."""
