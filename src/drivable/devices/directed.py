"""Directed 3-D scans (thesis appendix A.1.3: ``GetLaserscanDirectedM`` in, a list of angle
pairs; ``LaserscanDirectedM`` out, one scan per pair) and levelling (A.1.2: the attitude
sensor read, filtered, and the laser levelled).

For each tuple of joint angles: command the servos, wait until they stand (the servo model's
settle time, or until the controller reads back the command as well), take one scan. A
servo moves only for a command that differs from the one it last moved to by its dead band
(thesis 4.2.2): a plan with smaller steps would record angles the laser never had, so the
planner holds such a joint where it is until the steps add up to the dead band, drops the
scans that then repeat the one before, and says so; or refuses.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ..errors import DeviceError, DeviceGone, InputError
from ..geometry import Mount, chain_transforms, roll_tilt_mount
from ..sweep import Sweep
from .record import sweep_of_scans
from .scip import Urg
from .servo import ServoError, ServoJoint

POLICIES = ("merge", "refuse")


@dataclass
class PlanCommands:
    """A plan turned into servo commands: ``pwm [K, J]`` for the scans kept, ``held`` the
    joint steps held back as under the dead band, ``dropped`` the scans that then repeated the
    one before, out of ``requested``. Every tuple of the plan is accounted for (thesis
    A.1.3: one scan per tuple): ``scan_of [S]`` is the scan that answers tuple i (-1: none),
    and ``notes`` names each tuple that did not get a scan of its own, and why."""

    pwm: np.ndarray
    held: int
    dropped: int
    requested: int
    deadband_ticks: tuple[float, ...]
    scan_of: np.ndarray | None = None
    notes: tuple[tuple[int, str], ...] = ()

    @property
    def skipped(self) -> int:
        """Tuples without any scan: out of a joint's reach."""
        return 0 if self.scan_of is None else int(np.sum(self.scan_of < 0))

    def summary(self) -> str:
        parts = []
        if self.held:
            band = "/".join(f"{b:g}" for b in self.deadband_ticks)
            parts.append(
                f"{self.held} joint steps under the dead band ({band} ticks) held until they "
                f"add up; {self.dropped} of {self.requested} scans merged into the one before"
            )
        if self.skipped:
            first = next(why for _, why in self.notes if why.startswith("skipped"))
            parts.append(f"{self.skipped} of {self.requested} tuples skipped ({first})")
        if not parts:
            return f"{self.requested} scans, every step at least the servos' dead band"
        return "; ".join(parts) + f"; {len(self.pwm)} taken"


def plan_commands(
    plan_deg, joints: list[ServoJoint], policy: str = "merge", names=None
) -> PlanCommands:
    """PWM commands for a plan ``[S, J]`` (deg, chain order), dead band observed (see the
    module's text); a tuple a joint cannot reach (its command outside the servo's PWM range)
    is skipped, and named. ``policy`` ``refuse`` raises instead of merging or skipping.
    ``names``: the joints' names for the notes (default ``joint k``)."""
    plan = np.atleast_2d(np.asarray(plan_deg, float))
    if plan.shape[1] != len(joints):
        raise InputError("plan", f"{plan.shape[1]} angles a scan for {len(joints)} joints")
    if policy not in POLICIES:
        raise InputError("plan", f"unknown dead-band policy {policy!r} ({', '.join(POLICIES)})")
    names = list(names or [f"joint {k}" for k in range(len(joints))])
    models = [j.model for j in joints]
    # eq. 3.5 unclipped: a command past the range is out of reach, not the range's end
    raw = np.column_stack(
        [np.rint(m.ticks_per_degree * plan[:, k] + m.offset_ticks) for k, m in enumerate(models)]
    )
    lo = np.array([m.pwm_min for m in models])
    hi = np.array([m.pwm_max for m in models])
    band = np.array([m.deadband_ticks for m in models])
    held = dropped = 0
    scan_of = np.full(len(plan), -1, np.int64)
    notes: list[tuple[int, str]] = []
    kept: list[np.ndarray] = []
    for i, row in enumerate(raw):
        out = np.flatnonzero(~np.isfinite(row) | (row < lo) | (row > hi))
        if out.size:
            k = int(out[0])
            why = (
                f"skipped: {names[k]} at {plan[i, k]:g} deg needs {row[k]:.0f} ticks, outside "
                f"its reach of {lo[k]:.0f}-{hi[k]:.0f}"
            )
            if policy == "refuse":
                raise InputError("plan", f"tuple {i}: {why[9:]}")
            notes.append((i, why))
            continue
        ticks = row.astype(np.int64)
        if not kept:
            kept.append(ticks)
            scan_of[i] = 0
            continue
        last = kept[-1]
        step = np.abs(ticks - last)
        small = (step > 0) & (step < band)
        if small.any() and policy == "refuse":
            k = int(np.flatnonzero(small)[0])
            raise InputError(
                "plan",
                f"scan {i} moves {names[k]} by {int(step[k])} ticks, under its dead band of "
                f"{band[k]:g}: the servo would not move (use the merge policy, or fewer scans)",
            )
        held += int(small.sum())
        new = np.where(step >= band, ticks, last)
        if (new == last).all():
            dropped += 1
            scan_of[i] = len(kept) - 1
            notes.append(
                (i, f"merged: under the dead band, the command of scan {len(kept) - 1} again")
            )
            continue
        kept.append(new)
        scan_of[i] = len(kept) - 1
    if not kept:
        raise InputError("plan", f"no tuple within the joints' reach ({notes[0][1][9:]})")
    return PlanCommands(
        np.array(kept, np.int64), held, dropped, len(plan), tuple(band), scan_of, tuple(notes)
    )


def directed_sweep(
    urg: Urg,
    joints: list[ServoJoint],
    plan_deg,
    *,
    mount: Mount | None = None,
    policy: str = "merge",
    readback: bool = False,
    gravity=None,
    progress=None,
    scan=None,
    on_scan=None,
) -> tuple[Sweep, PlanCommands]:
    """One scan per tuple of ``plan_deg`` from a started laser, the servos moved and waited
    for; the sweep records the commands (``pwm``), the angles they stand for (``joints``), each
    scan's host time and ``gravity`` where given (cloud frame). ``scan()`` takes each scan
    (default ``urg.scan``; the live robot's retries a failed one); ``on_scan(scan,
    angles_deg)`` hears each scan with the joint angles its commands stand for."""
    scan = urg.scan if scan is None else scan
    mount = roll_tilt_mount() if mount is None else mount
    if mount.n_joints != len(joints):
        raise InputError("plan", f"the mount has {mount.n_joints} joints, {len(joints)} servos")
    commands = plan_commands(plan_deg, joints, policy, [j.name for j in mount.joints])
    last = [None] * len(joints)
    scans = []
    for k, row in enumerate(commands.pwm):
        wait = 0.0
        t_cmd = time.monotonic()
        for j, joint in enumerate(joints):
            if last[j] == row[j]:
                continue
            joint.controller.set_ticks(joint.channel, int(row[j]))
            # from an unknown start, the longest turn the servo can make
            delta = (
                abs(joint.angle_deg(row[j]) - joint.angle_deg(last[j]))
                if last[j] is not None
                else (joint.model.pwm_max - joint.model.pwm_min) / joint.model.ticks_per_degree
            )
            wait = max(wait, float(joint.model.settle_time(delta)))
            last[j] = int(row[j])
        if readback:
            _wait_readback(joints, row, t_cmd + max(wait, 1.0))
        time.sleep(max(0.0, t_cmd + wait - time.monotonic()))
        try:
            scans.append(scan())
        except DeviceError as exc:  # gone past the driver's patience: keep what was taken
            partial = None
            if scans:
                done = _joint_angles(joints, commands.pwm[: len(scans)])
                partial = sweep_of_scans(
                    urg, scans, np.radians(done), mount, pwm=commands.pwm[: len(scans)],
                    gravity=gravity,
                )  # fmt: skip
            raise DeviceGone(exc.source, exc.problem, partial) from None
        if on_scan is not None:
            on_scan(scans[-1], [j.angle_deg(int(p)) for j, p in zip(joints, row)])
        if progress is not None:
            progress(k + 1, len(commands.pwm))
    angles = _joint_angles(joints, commands.pwm)
    sweep = sweep_of_scans(urg, scans, np.radians(angles), mount, pwm=commands.pwm, gravity=gravity)
    return sweep, commands


def _joint_angles(joints: list[ServoJoint], pwm) -> np.ndarray:
    """The joint angles (deg) the commands ``pwm`` [S, J] stand for."""
    return np.column_stack([[j.angle_deg(p) for p in pwm[:, k]] for k, j in enumerate(joints)])


def _wait_readback(joints: list[ServoJoint], row, deadline: float) -> None:
    """Until every controller reads back the command it was sent (a Maestro reports its
    position as it ramps)."""
    while True:
        if all(j.controller.get_ticks(j.channel) == int(row[k]) for k, j in enumerate(joints)):
            return
        if time.monotonic() > deadline:
            raise ServoError(joints[0].controller.name, "the servos did not reach the command")
        time.sleep(0.005)


class GravityFilter:
    """The attitude sensor's readings low-pass filtered (an exponential mean, time constant
    ``tau`` seconds at ``rate`` Hz): a robot's vibration shakes the accelerometer, gravity
    does not change."""

    def __init__(self, tau: float = 0.5, rate: float = 50.0):
        self.alpha = 1.0 - np.exp(-1.0 / (tau * rate))
        self.value: np.ndarray | None = None

    def update(self, accel) -> np.ndarray:
        a = np.asarray(accel, np.float64)
        self.value = a.copy() if self.value is None else self.value + self.alpha * (a - self.value)
        return self.value


def level_joints(accel, mount: Mount | None = None) -> np.ndarray:
    """Joint angles (deg, chain order) that make the scan plane level: the laser's z axis
    along the accelerometer's reading at rest (which points up, against gravity), in the
    robot's frame. Solved through the mount's own chain, so any roll-tilt or pan-tilt
    convention holds."""
    mount = roll_tilt_mount() if mount is None else mount
    up = np.asarray(accel, np.float64)
    norm = np.linalg.norm(up)
    if not np.isfinite(norm) or norm < 1e-6:
        raise InputError("accelerometer", "a reading without a direction")
    up = up / norm

    def residual(q):
        rot, _ = chain_transforms(mount, q[None, :])
        return rot[0][:, 2] - up

    fit = least_squares(residual, np.zeros(mount.n_joints), bounds=(-np.pi / 2, np.pi / 2))
    if np.linalg.norm(fit.fun) > 1e-6:
        raise InputError("accelerometer", "the mount cannot level the laser this far")
    return np.degrees(fit.x)


def hold_joints(joints: list[ServoJoint], angles_deg) -> tuple[float, ...]:
    """Command each joint to its angle and wait until the servos stand (the model's turn and
    settling time, from where the controller says each stood, else from the far end of its
    range). Returns the angles the commands stand for (deg: whole ticks)."""
    wait = 0.0
    for joint, angle in zip(joints, angles_deg):
        ticks = joint.ticks(float(angle))
        try:
            before = joint.controller.get_ticks(joint.channel)
        except (ServoError, OSError):
            before = None
        m = joint.model
        if before is None or not m.pwm_min <= before <= m.pwm_max:
            delta = (m.pwm_max - m.pwm_min) / m.ticks_per_degree
        else:
            delta = abs(joint.angle_deg(ticks) - joint.angle_deg(before))
        joint.controller.set_ticks(joint.channel, ticks)
        wait = max(wait, float(m.settle_time(delta)))
    time.sleep(wait)
    return tuple(j.angle_deg(j.ticks(float(a))) for j, a in zip(joints, angles_deg))


def gravity_of(accel) -> np.ndarray:
    """Gravity's direction in the robot's frame from an accelerometer at rest (which reads
    the reaction, up)."""
    a = np.asarray(accel, np.float64)
    return -a / np.linalg.norm(a)
