"""A simulator of the thesis' hardware in RoboCup Rescue arenas, with ground truth.

It is the project's ``skimage.data``: the demo's input and the tests' known answers.
"""

from ..hardware import HOKUYO_URG04LX, LaserModel, ServoModel, scan_plan
from .scanner import simulate_sweep
from .scenes import SCENES, build_scene
from .truth import Truth, read_truth, truth_path_for, write_truth

__all__ = [
    "HOKUYO_URG04LX",
    "LaserModel",
    "SCENES",
    "ServoModel",
    "Truth",
    "build_scene",
    "read_truth",
    "scan_plan",
    "simulate_sweep",
    "truth_path_for",
    "write_truth",
]
