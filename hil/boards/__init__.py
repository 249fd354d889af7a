"""The boards on a robot's CAN bus, as the harness emulates them: SwarmBot
frames, the quad-rotor flight controller.
"""
