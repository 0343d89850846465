"""The tf tree on hand-built transforms whose answers are worked out by hand."""

import math

import numpy as np

from drivable.tf import TransformBuffer, slerp


def _yaw(deg):
    a = math.radians(deg) / 2
    return (0.0, 0.0, math.sin(a), math.cos(a))


def test_a_chain_of_static_and_dynamic_links():
    """odom <- base_link at (1, 2, 0) turned 90 deg; base_link <- laser 0.1 m ahead and 0.4 m
    up: the laser's origin lies at (1, 2.1, 0.4) in odom, and odom's origin seen from the
    laser is the inverse."""
    tf = TransformBuffer()
    tf.add("odom", "base_link", 5.0, (1.0, 2.0, 0.0), _yaw(90))
    tf.add("base_link", "laser", 0.0, (0.1, 0.0, 0.4), (0, 0, 0, 1), static=True)
    t = tf.lookup("odom", "laser", 5.0)
    assert np.allclose(t.apply([[0.0, 0.0, 0.0]]), [[1.0, 2.1, 0.4]])
    assert math.isclose(t.yaw, math.pi / 2)
    back = tf.lookup("laser", "odom", 5.0)
    assert np.allclose(back.apply(t.apply([[0.3, -0.2, 0.1]])), [[0.3, -0.2, 0.1]])
    # a sibling: base_link <- imu; laser -> imu goes through base_link
    tf.add("base_link", "imu", 0.0, (0.0, 0.0, 0.1), (0, 0, 0, 1), static=True)
    assert np.allclose(tf.lookup("imu", "laser").apply([[0, 0, 0]]), [[0.1, 0.0, 0.3]])


def test_a_moving_link_is_interpolated_and_unknown_outside_its_span():
    tf = TransformBuffer()
    tf.add("odom", "base_link", 0.0, (0.0, 0.0, 0.0), _yaw(0))
    tf.add("odom", "base_link", 1.0, (2.0, 0.0, 0.0), _yaw(90))
    mid = tf.lookup("odom", "base_link", 0.5)
    assert np.allclose(mid.translation, [1.0, 0.0, 0.0])
    assert math.isclose(mid.yaw, math.pi / 4)
    assert tf.lookup("odom", "base_link", -0.1) is None  # before the first: unknown
    assert tf.lookup("odom", "base_link", 1.2) is not None  # just after the newest: newest
    assert tf.lookup("odom", "base_link", 2.0) is None  # long after: stale
    assert tf.lookup("map", "base_link") is None  # not connected


def test_slerp_takes_the_short_way():
    """Half way from 170 deg to -170 deg is 180 deg (20 deg the short way), not 0."""
    q = slerp(_yaw(170), _yaw(-170), 0.5)
    assert math.isclose(abs(2 * math.atan2(q[2], q[3])), math.pi, abs_tol=1e-9)
