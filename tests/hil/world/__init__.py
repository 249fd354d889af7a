"""Tests of hil/world/."""
