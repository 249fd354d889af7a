"""Tests of hil/scenarios/."""
