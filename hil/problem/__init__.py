"""The problems both the firmware and the float64 reference solve: Algorithm
1's parameters and limits, and the fixed-point formats shared with the
firmware.
"""
