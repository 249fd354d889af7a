"""Sensors of the emulated world: overhead camera, Vicon and neighbour relay,
IR ring, light sensor.
"""
