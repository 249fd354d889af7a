"""Tests of hil/links/."""
