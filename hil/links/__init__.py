"""A node's links: the radio (a pty carrying MAVLink 2) and its on-board CAN
bus (emulator).
"""
