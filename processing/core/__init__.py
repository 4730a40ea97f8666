"""Shared math for the desktop and the device: numpy/scipy only, no I/O.

Nothing in here imports another part of this project outside processing.core.
"""
