"""Shared geometry: the Kinect V2 camera model and the station frame.

A leaf package: it imports no other project package, so drivers (which fill the camera
model in from the device), the pipeline (which computes with it) and the simulator can
all use it without depending on each other.
"""
