"""Tests of hil/reference/."""
