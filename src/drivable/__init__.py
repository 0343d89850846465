"""drivable: where can a mobile robot drive? Terrain classification from actuated 2-D laser
sweeps and 3-D LiDAR scans, after Dillenberger (Koblenz 2009) and beyond.

The Python API mirrors the command line::

    sweep = drivable.read_sweep("sweep.npz")     # [S, B] depth image + joint angles
    cloud = drivable.assemble(sweep)              # [N, 3] points + reading index
    cloud = drivable.read_cloud("scan.bin")       # KITTI .bin, .npy, .pcd, .ply, .las
    result = drivable.classify(sweep)             # labels per reading and per cell
    drivable.set_threads(1)                       # the kernels' threads (default: all cores)
"""

from ._lazy import lazy_names

# the public names and the module each lives in; loaded on first use, so that a driver or
# ``drivable --help`` does not pay for numba, scipy and pydantic
_WHERE = {
    "Cloud": "types",
    "InputError": "errors",
    "Joint": "geometry",
    "Label": "labels",
    "Mount": "geometry",
    "Result": "pipeline",
    "Sweep": "sweep",
    "assemble": "sweep",
    "classify": "pipeline",
    "pan_tilt_mount": "geometry",
    "read_cloud": "io",
    "read_sweep": "sweep",
    "roll_tilt_mount": "geometry",
    "set_threads": "_threads",
    "threads": "_threads",
    "write_cloud": "io",
    "write_sweep": "sweep",
}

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

__getattr__, __dir__ = lazy_names(__name__, _WHERE)
