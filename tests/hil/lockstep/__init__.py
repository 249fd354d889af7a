"""Tests of hil/lockstep/."""
