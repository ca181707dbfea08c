"""
The backend interface: what the hardware bridge asks of a bus to the drives, in one vocabulary.

Pure (no clock, no I/O, no ROS).  A backend (the I/O board's link, CiA 402 drives over CANopen,
the next bus) is one class that implements :class:`Backend`; the bridge node holds one object of
it, found by name in :mod:`scara_hardware.backends`, and never asks which one it is.  The split is
ros2_control's ``SystemInterface`` (configure, activate, read, write, error): the drive rules
(:class:`~scara_hardware.safety.DriveSafety`, :class:`~scara_hardware.drive.Drive`, the torque
limits, the controlled stop) stay above every backend, once.

The vocabulary:

* **sample** (:class:`JointSample`): what the drives measured at one sample, in SI units, stamped
  with the sample's time on this host's clock;
* **command** (:meth:`Backend.command`): the torques [N m] to apply from the next sample (already
  within the motors' limits: :class:`~scara_hardware.drive.Drive` clamps), and whether the outputs
  are powered; a backend converts and never clamps again;
* **want** (:attr:`BusEvents.want`): the output state the drives are to be in, one of
  :data:`WANTS` (a backend whose drives have a state machine follows it; others ignore it);
* **up / lost**: the drives became reachable (a session, a configured bus: a line for the log) /
  unreachable (what was lost, e.g. 'link to the board', and why);
* **fault** (kind, text): a latched fault the backend detected, of the kinds
  :class:`~scara_hardware.safety.DriveSafety` knows (``drive``, ``heartbeat``, ``can_bus``,
  ``board``, ``internal``, ...);
* **info / warning / error**: a line for the log (an error is throttled by the node);
* **diagnostics** (:meth:`Backend.diagnostics`): the backend's figures for /diagnostics, with the
  real-time settings its own thread applied under ``realtime``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Callable, Mapping

__all__ = ['Backend', 'BusEvents', 'JointSample', 'WANTS']

WANTS = ('enabled', 'quick_stop', 'disabled')


@dataclass
class JointSample:
    """One sample of both joints as the drives measured it."""

    stamp: int  # ns: the sample's time, on this host's clock
    position: list[float]  # rad
    velocity: list[float]  # rad/s
    applied: list[float]  # N m: the torque the drives applied over the sample that ends


@dataclass
class BusEvents:
    """
    The bridge's callbacks; a backend calls them on its own thread with its ``lock`` held.

    ``sample(JointSample)``, ``up(text)``, ``lost(what, why)``, ``fault(kind, text)``,
    ``info(text)``, ``warning(text)``, ``error(text)``; ``want()`` returns one of :data:`WANTS`.
    """

    sample: Callable[[JointSample], None]
    up: Callable[[str], None]
    lost: Callable[[str, str], None]
    fault: Callable[[str, str], None]
    info: Callable[[str], None]
    warning: Callable[[str], None]
    error: Callable[[str], None]
    want: Callable[[], str]


class Backend(ABC):
    """
    One bus to the arm's two joint drives, as the hardware bridge runs it.

    Made by :meth:`from_parameters` from the bridge's parameters; :meth:`start` starts its thread,
    :meth:`stop` stops under control and ends the thread, :meth:`close` leaves the bus.  Every
    other call may come from any thread and takes :attr:`lock`.
    """

    #: The lock the backend calls :class:`BusEvents` under; the node takes it too.
    lock: Any
    #: What the backend is connected to, for the log and /diagnostics ('UDP 127.0.0.1:9750').
    where: str = ''
    #: The name of its /diagnostics status ('hardware_bridge: ' + title).
    title: str = ''
    #: The drives brake to standstill on their own in a controlled stop (a CiA 402 quick stop);
    #: otherwise the bridge sends the braking torque of its brake law every sample.
    brakes_itself: bool = False
    #: Why the outputs may not be enabled over this bus ('' when they may): e.g. no key.
    unauthenticated: str = ''

    @classmethod
    @abstractmethod
    def from_parameters(
        cls, p: Mapping[str, Any], model, events: BusEvents, realtime, clock_ns
    ) -> 'Backend':
        """
        Return the backend for the bridge's parameters ``p``.

        ``model``: the robot model; ``realtime``: the real-time settings of its thread;
        ``clock_ns()``: this host's clock [ns] (the node's).  ValueError when a parameter or a
        file it names is unusable (the message says which).
        """

    @abstractmethod
    def start(self) -> None:
        """Start the thread that talks to the drives."""

    @abstractmethod
    def stop(self) -> None:
        """Stop under control (the drives' own stop where they have one) and end the thread."""

    @abstractmethod
    def close(self) -> None:
        """Leave the bus (after :meth:`stop`)."""

    @abstractmethod
    def command(self, torque: tuple[float, float], enable: bool) -> None:
        """Apply ``torque`` [N m, within limits] from the next sample (powered if ``enable``)."""

    def answered(self, stamp: int) -> None:
        """Note that a fresh command answering the sample stamped ``stamp`` [ns] came."""

    def reset(self) -> None:
        """Clear the drives' own faults too (the operator's ``~/reset``)."""

    def configure(self, p: Mapping[str, Any]) -> None:
        """Take the live parameters' new values ``p`` (lock held)."""

    @abstractmethod
    def diagnostics(self) -> dict:
        """Return its figures for /diagnostics; its thread's real-time settings: ``realtime``."""

    @abstractmethod
    def summary(self) -> str:
        """Return one line of counts for the log when the bridge stops."""

    def describe(self) -> str:
        """Return what the bridge runs over, for its first log line."""
        return self.where
