"""The robot's runtime (thesis appendix A.1): a dispatcher routing typed messages between
modules, each a thread with its own queue; the laser-scanner, obstacle-detection, map and
output modules; :class:`RobotSpec` says what makes a robot and :func:`build_robot` wires it
(to the devices, the simulated sensor head or a ROS 2 robot). Names load on first use, so
that :mod:`.spec` stays light."""

from .._lazy import lazy_names

_WHERE = {
    "Dispatcher": "bus",
    "Inbox": "bus",
    "Module": "bus",
    "Robot": "robot",
    "RobotSpec": "spec",
    "build_robot": "robot",
}

__all__ = sorted(_WHERE)

__getattr__, __dir__ = lazy_names(__name__, _WHERE)
