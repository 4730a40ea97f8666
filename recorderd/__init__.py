"""recorderd: the device daemon. Records the line-in to rotating WAV segments."""

__version__ = "0.1.0"
