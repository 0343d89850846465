"""drivable: where can a mobile robot drive? Terrain classification from actuated 2-D laser
sweeps and 3-D LiDAR scans, after Dillenberger (Koblenz 2009) and beyond.

The Python API mirrors the command line::

    sweep = drivable.read_sweep("sweep.npz")     # [S, B] depth image + joint angles
    cloud = drivable.assemble(sweep)              # [N, 3] points + reading index
    cloud = drivable.read_cloud("scan.bin")       # KITTI .bin, .npy, .pcd, .ply, .las
    result = drivable.classify(sweep)             # labels per reading and per cell
    drivable.set_threads(1)                       # the kernels' threads (default: all cores)
"""

from ._threads import set_threads, threads
from .errors import InputError
from .geometry import Joint, Mount, pan_tilt_mount, roll_tilt_mount
from .io import read_cloud, write_cloud
from .labels import Label
from .pipeline import Result, classify
from .sweep import Sweep, assemble, read_sweep, write_sweep
from .types import Cloud

__version__ = "0.1.0"

__all__ = [
    "Cloud",
    "InputError",
    "Joint",
    "Label",
    "Mount",
    "Result",
    "Sweep",
    "assemble",
    "classify",
    "pan_tilt_mount",
    "read_cloud",
    "read_sweep",
    "roll_tilt_mount",
    "set_threads",
    "threads",
    "write_cloud",
    "write_sweep",
]
