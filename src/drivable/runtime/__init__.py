"""The robot's runtime (thesis appendix A.1): a dispatcher routing typed messages between
modules, each a thread with its own queue; the laser-scanner, obstacle-detection, map and
output modules; :func:`simulated_robot` wires them to the simulated sensor head."""

from .bus import Dispatcher, Inbox, Module
from .robot import Robot, simulated_robot

__all__ = ["Dispatcher", "Inbox", "Module", "Robot", "simulated_robot"]
