"""The line-in simulator (SIGNAL.md): motion -> five accelerometers -> multiplexer -> sound card -> WAV + truth.

One concept per module: settings (LineInSettings), timing (the RC timer), board
(sensors), kinematics (specific force), scenes (what the sensors go through),
linein (the board's outputs), recorder (the sound card), truth, render.
"""
from .board import Board, make_board
from .kinematics import Trajectory
from .render import RangeRecording, Recording, Take, render_linein, render_range, render_recording, render_take
from .scenes import RangeSchedule, TakeTimeline
from .settings import LineInSettings
from .sweep import signal_range_settings
from .truth import Truth

__all__ = ["Board", "LineInSettings", "RangeRecording", "RangeSchedule", "Recording", "Take", "TakeTimeline",
           "Trajectory", "Truth", "make_board", "render_linein", "render_range", "render_recording", "render_take",
           "signal_range_settings"]
