"""Tests of hil/sensors/."""
