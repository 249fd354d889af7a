"""Scenario files (the TOML files in this folder): reading, validation, and the
node parameters a scenario sets.
"""
