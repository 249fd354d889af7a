"""ctypes bindings of the firmware's host library (build/host/libcovctl.so):
the coverage and camera cores and the position PID.
"""
