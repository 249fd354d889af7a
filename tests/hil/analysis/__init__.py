"""Tests of hil/analysis/."""
