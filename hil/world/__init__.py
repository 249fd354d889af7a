"""The emulated bodies: SwarmBot unicycles and quad-rotors, moved by what their
boards are commanded.
"""
