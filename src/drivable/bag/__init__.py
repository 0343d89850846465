"""Robot logs: ROS 1 and ROS 2 bags (sqlite3 and MCAP) in, sweeps out; and the results of a
bag's classification as a ROS 2 bag in MCAP storage (optional extra ``drivable[bag]``).

- :mod:`.reader`: opening a bag with ``rosbags`` and what ``drivable bag info`` prints;
- :mod:`.rig`: the rig file (TOML) that says how topics become sweeps;
- :mod:`.sweeps`: scans and joint angles to sweeps, one joint angle per beam, half-nods,
  the scan latency estimated from the data;
- :mod:`.results`: ``results.mcap`` (PointCloud2 with labels, OccupancyGrid, tf);
- :mod:`.simulate`: simulated bags with their true latency and mount, as known answers.
"""

from __future__ import annotations

from ..errors import InputError

EXTRA = "pip install 'drivable[bag]'"


def require_rosbags(source: object = "bag"):
    """The ``rosbags`` package, or one line saying what to install."""
    try:
        import rosbags  # noqa: F401
    except ImportError:
        raise InputError(source, f"reading and writing bags needs rosbags: {EXTRA}") from None
