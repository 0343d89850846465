"""What the live benchmarks share: Cyclone DDS held to loopback with the one peer
127.0.0.1 (as the tests hold it), and the simulated street a LiDAR benchmark plays without a
real scan."""

from __future__ import annotations

import numpy as np

LOOPBACK = (
    '<CycloneDDS><Domain id="any"><General><Interfaces><NetworkInterface name="lo" '
    'multicast="false"/></Interfaces><AllowMulticast>false</AllowMulticast></General>'
    "<Discovery><ParticipantIndex>auto</ParticipantIndex><Peers><Peer "
    'Address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>'
)


def street_cloud() -> np.ndarray:
    """A simulated street of 64 rings x 1940 azimuths (about 124k points), x y z intensity."""
    from drivable.sim.lidar import simulate_lidar, street

    pts, _, _ = simulate_lidar(
        street(np.random.default_rng(1), 1.73), 1.73, rings=64, azimuths=1940, seed=1
    )
    return np.column_stack([pts, np.ones(len(pts))]).astype(np.float32)
