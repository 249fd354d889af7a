"""The lockstep exchange with the node processes: their supervision, the
ground-station bridge, progress.
"""
