"""
The bridge's drives: conversions between the I/O board and the joints, and the drive logic.

Pure: no clock, no I/O, no ROS; the bridge node adapts it to topics and services.

Board samples in: 32-bit quadrature counters unwrapped to rad (offsets, signs), velocities in
rad/s, the DAC values the board applied as torques, the board's sample time mapped to this
host's clock.  Torques out: saturated at the motors' limits, converted with the drive gain and
clamped to the DAC's range.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

from scara_model import saturate

from .link.counters import BoardClock, CounterUnwrapper
from .link.protocol import dac_to_volts, HelloReply, Status, volts_to_dac

__all__ = ['BoardSample', 'Drive', 'DriveIO']


@dataclass
class BoardSample:
    stamp: int  # ns: the board's sample time mapped to this host's clock
    position: list[float]  # rad
    velocity: list[float]  # rad/s
    applied: list[float]  # N m: what the board applied
    faults: list[str]  # fault kinds this sample latched
    first: bool  # the first sample of a link session


class DriveIO:
    def __init__(
        self,
        counts_per_rev: Sequence[int],
        signs: Sequence[int],
        offsets: Sequence[float],
        volts_per_newton_metre: Sequence[float],
        torque_limits: Sequence[float],
        volts_full_scale: float,
    ) -> None:
        self.counts_per_rev = tuple(int(c) for c in counts_per_rev)
        self.counters = [
            CounterUnwrapper(c, int(s), o) for c, s, o in zip(self.counts_per_rev, signs, offsets)
        ]
        self.clock = BoardClock()
        self.gain = tuple(volts_per_newton_metre)
        self.torque_limits = tuple(torque_limits)
        self.full_scale = volts_full_scale

    @classmethod
    def from_parameters(cls, p, model) -> 'DriveIO':
        return cls(
            p['counts_per_rev'],
            p['signs'],
            p['offsets'],
            p['volts_per_newton_metre'],
            model.torque_limits,
            model.volts_full_scale,
        )

    def check_board(self, reply: HelloReply) -> str:
        """Return what is wrong with the board a session opened to ('' when it matches)."""
        if reply.counts_per_rev != self.counts_per_rev:
            return (
                f'the board reports {reply.counts_per_rev} counts per rev, configured '
                f'{self.counts_per_rev}: check counts_per_rev'
            )
        return ''

    def reset(self) -> None:
        """Forget the counters' and the clock's history (a new link session)."""
        for c in self.counters:
            c.reset()
        self.clock.reset()

    def sample(self, st: Status, now_ns: int):
        """Return (stamp [ns], positions [rad], velocities [rad/s], applied torques [N m])."""
        pos = [self.counters[j].update(st.counter[j]) for j in (0, 1)]
        vel = [self.counters[j].velocity(st.velocity[j]) for j in (0, 1)]
        applied = [dac_to_volts(st.applied_dac[j], self.full_scale) / self.gain[j] for j in (0, 1)]
        # Stamped with the board's sample time (mapped to this clock), not with our receive time.
        return self.clock.stamp_ns(st.board_time_us, now_ns), pos, vel, applied

    def output(self, torque: Sequence[float]) -> tuple[int, int]:
        """Return the DAC values of torques [N m] (saturated at the motors' limits)."""
        return tuple(
            volts_to_dac(
                saturate(torque[j], self.torque_limits[j]) * self.gain[j], self.full_scale
            )
            for j in (0, 1)
        )


class Drive:
    """
    The drives as the bridge runs them: the safety rules, the conversions, every COMMAND sent.

    Pure: ``send(output, enable)`` puts a command on the bus: ``io`` converts (a DriveIO for the
    board link: DAC values; a CanopenIO for CiA 402 drives: per mille of the rated torque).  A
    torque goes out only while
    :attr:`DriveSafety.output_allowed <scara_sim.safety.DriveSafety.output_allowed>`; otherwise,
    and after every event that may have taken that away, 0 V with enable off.
    """

    def __init__(self, safety, io, send: Callable[[tuple[int, int], bool], None]) -> None:
        self.safety, self.io, self._send_command = safety, io, send

    def _send(self, torque: Sequence[float]) -> None:
        allowed = self.safety.output_allowed
        self._send_command(self.io.output(torque) if allowed else (0, 0), allowed)

    def zero(self) -> None:
        self._send((0.0, 0.0))

    def command(self, torque: Sequence[float]) -> None:
        """Take a joint_commands torque: it feeds the watchdog, and goes out when allowed."""
        self.safety.on_command()
        if self.safety.output_allowed:
            self._send(torque)

    def on_status(self, st: Status, now_ns: int) -> BoardSample:
        """Take a STATUS frame: the sample to publish, the faults it latched, whether first."""
        first = not self.safety.connected
        if first:
            self.safety.link_up()
            self.io.reset()
        stamp, pos, vel, applied = self.io.sample(st, now_ns)
        faults = self.safety.on_sample(pos, vel)
        if not self.safety.output_allowed:
            self.zero()
        return BoardSample(stamp, pos, vel, applied, faults, first)

    def latch(self, kind: str, why: str) -> bool:
        """Latch a fault (0 V); True when it is new."""
        new = self.safety.latch(kind, why)
        self.zero()
        return new

    def enable(self, on: bool) -> tuple[bool, str]:
        ok, message = self.safety.request_enable(on)
        if not self.safety.output_allowed:
            self.zero()
        return ok, message

    def estop(self) -> bool:
        """Latch the e-stop (0 V); True when it is new."""
        new = self.safety.request_estop()
        self.zero()
        return new

    def shutdown(self) -> None:
        """Disable the outputs and send 0 V a few times (a datagram may be lost)."""
        self.safety.enabled = False
        for _ in range(3):
            self.zero()
