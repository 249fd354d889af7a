"""Tests of hil/shadow/."""
