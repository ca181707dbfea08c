"""
A scenario run in real time through the hardware bridge: the arm, or fake hardware beside it.

:func:`run_on_hardware` starts the planner, the controller, the hardware bridge and a recorder as
processes (and the device emulator or the CiA 402 emulator, unless a real board or real drives
answer), waits until the bridge holds the link and every node matched the others, resets and
enables the drives, starts the path, watches the run to its end, switches the outputs off and
reads the bag back.  The steps are the functions below, in that order.
"""

from __future__ import annotations

import contextlib
from pathlib import Path
import time
from typing import Any, Callable, Mapping

import numpy as np
from scara_cia402.bus import udp_bus_port
from scara_model import ScaraModel
from vsfuzzy_analysis.runs import load_bag, Run
from vsfuzzy_ros.processes import NodeGroup, NodeSpec
from vsfuzzy_scenarios.scenario import Scenario

from .runner import (
    check_no_strangers,
    expected_nodes,
    live_view_spec,
    recorder_spec,
    RUN_SUBSCRIPTIONS,
    wait_until_matched,
)
from .watch import GraphWatch

__all__ = ['BridgeStopped', 'HARDWARE_SUBSCRIPTIONS', 'can_port', 'run_on_hardware']

HARDWARE_SUBSCRIPTIONS = {
    'controller': ('/joint_states', '/joint_reference'),
    'bridge': ('/joint_commands',),
    'recorder': RUN_SUBSCRIPTIONS['recorder'][:-1],  # no true states from a real arm
}


def _board_refused(watch: GraphWatch, name: str, board) -> bool:
    """Raise when the board answered BUSY: it drives the arm for another PC."""
    if watch.diagnostic_values().get('board_busy', '0') != '0':
        raise RuntimeError(
            f'{name}: the board at {board[0]}:{board[1]} is driving the arm for another PC (its '
            'session is alive): not started.  Wait for that run to end, or give the bridge '
            '-p takeover:=true to take the arm over'
        )
    return False


def _check_not_taken_over(watch: GraphWatch, name: str) -> None:
    if watch.diagnostic_values().get('taken_over', '0') != '0':
        raise RuntimeError(
            f"{name}: another PC took the board over during the run: the arm left this run's "
            "control, its results are not this controller's"
        )


class BridgeStopped(RuntimeError):
    """The hardware bridge stopped the arm mid-run (a fault or an e-stop); one line, why."""

    def __init__(self, message: str, values: dict[str, str]) -> None:
        super().__init__(message)
        self.values = values  # the bridge's last /diagnostics values


def _check_bridge_stopped(watch: GraphWatch, name: str) -> None:
    """
    Raise (one line) when the bridge latched a fault or an e-stop: the run cannot go on.

    Only once its stop is over (``output_mode`` 'off': a controlled stop brakes for up to
    ``brake_timeout``), so that stopping the nodes never cuts the brake short.
    """
    values = watch.diagnostic_values()
    if not values.get('faults') and values.get('estop') != 'True':
        return
    watch.wait_for(lambda: watch.diagnostic_values().get('output_mode', 'off') == 'off', 5.0)
    values = watch.diagnostic_values()
    brakes, samples = int(values.get('brakes', '0') or 0), values.get('brake_samples', '?')
    how = (
        f'braked to standstill in {samples} samples, then 0 V'
        if brakes and values.get('brake_timeouts', '0') == '0'
        else 'outputs to 0 V'
    )
    why = values.get('faults') or 'emergency stop'
    raise BridgeStopped(f'{name}: the hardware bridge stopped the arm ({how}): {why}', values)


def can_port(domain_id: int) -> int:
    """Return the UDP port of a run's emulated CAN bus: one per leased domain, never shared."""
    return udp_bus_port(domain_id, 'run')


@contextlib.contextmanager
def _board_ready(group: NodeGroup, name: str, board: tuple[str, int], timeout: float = 15.0):
    """Wait until the emulator (if the group has one) holds its port; RuntimeError if it died."""
    proc = group.procs.get('emulator')
    if proc is not None:
        ready = Path(next(a for a in _after(proc.spec.args, '--ready-file')))
        deadline = time.monotonic() + timeout
        while not ready.exists():
            if proc.returncode is not None:
                raise RuntimeError(
                    f'{name}: the device emulator did not start (exit code {proc.returncode}), '
                    f'so no bridge was started:\n{proc.tail()}'
                )
            if time.monotonic() > deadline:
                raise RuntimeError(f'{name}: the device emulator was not ready within {timeout} s')
            time.sleep(0.02)
    yield


def _after(args, option):
    it = iter(args)
    for a in it:
        if a == option:
            yield next(it)


def _payload_args(scenario: Scenario) -> tuple[str, ...]:
    """Return the emulators' payload options: the scenario's payload on the emulated arm."""
    return (
        '--payload-mass',
        str(scenario.sim.get('payload_mass', 0.0)),
        '--payload-inertia',
        str(scenario.sim.get('payload_inertia', 0.0)),
    )


def _fresh_ready_file(log_dir: Path) -> Path:
    """Return the file an emulator creates once it serves (none left from an earlier run)."""
    ready = log_dir / 'emulator.ready'
    ready.unlink(missing_ok=True)
    return ready


def _canopen_fake_hardware(
    scenario: Scenario,
    model: ScaraModel,
    first_pose,
    log_dir: Path,
    domain_id: int,
    can: tuple[str, str],
    bridge: dict,
    emulator_args: tuple[str, ...] | None,
    timing: str,
) -> tuple[dict, list[NodeSpec]]:
    """Return the bridge's CANopen parameters and the CiA 402 emulator (none for real drives)."""
    port = can_port(domain_id) if can[0] == 'udp_multicast' else 0
    bridge = {
        'backend': 'canopen',
        'can_interface': can[0],
        'can_channel': can[1],
        'can_port': port,
        # Board-synchronous on the emulator: a SYNC may wait one period for the last
        # sample's command (the emulated bus's round trip costs what a real bus's does not).
        **({'sync_hold': model.sample_time} if timing == 'board' and emulator_args is not None
           else {}),
        **bridge,
    }
    if emulator_args is None:
        return bridge, []
    options = (
        '--can-interface',
        can[0],
        '--can-channel',
        can[1],
        '--can-port',
        str(port),
        '--ready-file',
        str(_fresh_ready_file(log_dir)),
        '--initial',
        *map(str, first_pose),
        *_payload_args(scenario),
        *emulator_args,
    )
    return bridge, [NodeSpec('emulator', 'scara_fake_hardware', 'cia402_emulator', {}, options)]


def _board_fake_hardware(
    scenario: Scenario,
    first_pose,
    log_dir: Path,
    board: tuple[str, int],
    bridge: dict,
    emulator_args: tuple[str, ...],
    timing: str,
) -> tuple[dict, list[NodeSpec]]:
    """Return the bridge's parameters and the device emulator, paired by a key of this run."""
    # A key of this run's own: this run's bridge can only pair with this run's emulator, never
    # with another run's board on the same address.
    from scara_board_link.keys import create_key

    if not bridge.get('key_file') and not bridge.get('allow_unauthenticated'):
        key = log_dir / 'board.key'
        key.unlink(missing_ok=True)
        create_key(key)
        bridge['key_file'] = str(key)
        emulator_args = ('--key-file', str(key), *emulator_args)
    emulator_args = ('--ready-file', str(_fresh_ready_file(log_dir)), *emulator_args)
    options = (
        '--udp',
        f'{board[0]}:{board[1]}',
        '--initial',
        *map(str, first_pose),
        *_payload_args(scenario),
        # On the wall clock the board must keep wall time through host stalls
        # (a real board's timer does); board-synchronous runs pause with it.
        *(('--catch-up',) if timing == 'realtime' else ()),
        *emulator_args,
    )
    return bridge, [NodeSpec('emulator', 'scara_fake_hardware', 'device_emulator', {}, options)]


def _control_nodes(
    scenario: Scenario,
    model: ScaraModel,
    ref,
    board: tuple[str, int],
    can: tuple[str, str] | None,
    bridge: dict,
    timing: str,
) -> list[NodeSpec]:
    """Return the bridge, the controller and the planner of a hardware run."""
    from scara_hardware.bridge_settings import speed_limits_for_path

    node_timing = 'lockstep' if timing == 'board' else 'realtime'
    return [
        NodeSpec(
            'bridge',
            'scara_hardware',
            'hardware_bridge',
            {
                **({} if can else {'address': board[0], 'port': board[1]}),
                'publish_clock': timing == 'board',
                # The path's needs plus the margin (the shipped paths': the default).
                'speed_limits': speed_limits_for_path(np.abs(ref.omega).max(axis=0), model),
                **bridge,
            },
        ),
        NodeSpec(
            'controller',
            'vsfuzzy_controller',
            'controller',
            {**scenario.controller, 'timing': node_timing},
        ),
        # The planner keeps holding the last pose after the path (no exit): a lock-step controller
        # without references would stop answering and rightly trip the bridge's watchdog.
        NodeSpec(
            'planner',
            'path_planner',
            'planner',
            {**scenario.planner, 'timing': node_timing, 'autostart': False},
        ),
    ]


class _Services:
    """The services a hardware run calls, their clients created before anything moves."""

    def __init__(self, watch: GraphWatch, name: str) -> None:
        from std_srvs.srv import SetBool, Trigger

        self.watch, self.name = watch, name
        self.SetBool, self.Trigger = SetBool, Trigger
        # Every client exists before anything moves: creating endpoints mid-run sets off
        # discovery traffic that stalled the Python nodes for tens of ms here (and tripped the
        # watchdog).
        self.clients = {
            'hardware_bridge/enable': watch.node.create_client(SetBool, 'hardware_bridge/enable'),
            'hardware_bridge/reset': watch.node.create_client(Trigger, 'hardware_bridge/reset'),
            'planner/start': watch.node.create_client(Trigger, 'planner/start'),
        }

    def call(self, service: str, request) -> None:
        client = self.clients[service]
        if not client.wait_for_service(timeout_sec=30.0):
            raise RuntimeError(f'{self.name}: service {service} did not appear')
        future = client.call_async(request)
        if not self.watch.wait_for(future.done, 10.0) or not future.result().success:
            raise RuntimeError(
                f'{self.name}: {service} failed: '
                f'{future.result().message if future.done() else "no answer"}'
            )

    def trigger(self, service: str) -> None:
        self.call(service, self.Trigger.Request())

    def enable(self, on: bool) -> None:
        self.call('hardware_bridge/enable', self.SetBool.Request(data=on))


def _discovered(watch: GraphWatch, timing: str) -> bool:
    """
    Tell whether the graph is wired, as discovered.

    The bridge's joint_states and the references reach the controller and the recorder, the
    controller's commands reach the bridge, and (board timing) the board's /clock reaches the
    planner and the controller.
    """

    def at_least(topic, publishers, subscribers):
        pubs, subs = watch.endpoints(topic)
        return pubs >= publishers and subs >= subscribers

    return (
        at_least('joint_states', 1, 2)
        and at_least('joint_reference', 1, 2)
        and at_least('joint_commands', 1, 1)
        and (timing != 'board' or at_least('/clock', 1, 2))
    )


def _wait_until_wired(
    watch: GraphWatch, group: NodeGroup, name: str, board: tuple[str, int], timing: str
) -> None:
    """Return once the bridge holds the link and every node discovered and matched the others."""
    if not watch.wait_for(
        lambda: (
            watch.diagnostic_values().get('connected') == 'True'
            or _board_refused(watch, name, board)
        ),
        30,
    ):
        raise RuntimeError(
            f'{name}: the bridge reported no board link within 30 s:\n{group["bridge"].tail()}'
        )
    if not watch.wait_for(lambda: _discovered(watch, timing), 30.0):
        raise RuntimeError(f'{name}: the nodes did not discover each other')
    # Matched too, before the arm moves: no reader misses the run's first samples.
    wait_until_matched(watch, group, name, HARDWARE_SUBSCRIPTIONS)


def _start_path(services: _Services, watch: GraphWatch, on_start) -> None:
    """Reset the drives' faults, enable them, hold the first pose, then start the path."""
    # The start sequence of a drive: fault reset, then enable (what the start-up storm of five
    # processes on a busy host latched, e.g. a drive that missed the bridge's heartbeat while
    # nothing moved, is logged by the bridge and cleared here once).
    services.trigger('hardware_bridge/reset')
    watch.spin(0.2)  # the drives' fault reset takes SYNCs
    services.enable(True)
    watch.spin(0.5)  # holding the first pose under control
    services.trigger('planner/start')
    if on_start is not None:
        on_start()


def _follow_path(
    watch: GraphWatch, group: NodeGroup, expected, name: str, domain_id: int, timeout: float
) -> None:
    """Return once the planner reports the path done; raise on what ends the run before."""
    deadline = time.monotonic() + timeout
    while not watch.planner_done():
        check_no_strangers(watch, expected, name, domain_id)
        _check_not_taken_over(watch, name)
        _check_bridge_stopped(watch, name)
        for process, proc in group.procs.items():
            if proc.returncode is not None:
                raise RuntimeError(
                    f'{name}: node {process} ended (exit code {proc.returncode}):\n{proc.tail()}'
                )
        if time.monotonic() > deadline:
            raise TimeoutError(f'{name}: the path did not complete within {timeout:.0f} s')
        watch.spin(0.1)


def _stop(services: _Services, watch: GraphWatch, group: NodeGroup, name: str) -> dict:
    """Switch the outputs off, stop the graph; return the bridge's last diagnostics values."""
    # Outputs off before the graph goes down (stopping the controller first would rightly trip
    # the bridge's watchdog), then a last diagnostics message.
    services.enable(False)
    watch.diagnostics.clear()  # the bridge's next status (the controller has its own)
    watch.wait_for(lambda: bool(watch.diagnostic_values()), 5.0)
    group.stop()
    values = watch.diagnostic_values()
    _check_not_taken_over(watch, name)
    return values


def run_on_hardware(
    scenario: Scenario,
    model: ScaraModel,
    bag: Path,
    *,
    domain_id: int,
    board: tuple[str, int] = ('127.0.0.1', 9750),
    emulator_args: tuple[str, ...] | None = (),
    bridge: Mapping[str, Any] | None = None,
    log_dir: Path | None = None,
    timeout: float | None = None,
    timing: str = 'board',
    live: tuple[str, int] | None = None,
    can: tuple[str, str] | None = None,
    on_start: Callable[[], None] | None = None,
) -> tuple[Run, dict[str, str]]:
    """
    Return the scenario in real time through the hardware bridge.

    Planner, controller, bridge and a recorder as processes (plus the device emulator unless
    ``emulator_args`` is None — then a real board must answer at ``board``).  The bridge is
    enabled, the planner started, and the run ends when the path is done.  Returns the run and the
    bridge's last diagnostics values.

    ``timing='board'``: the board is the clock — the bridge publishes /clock from its sample time
    and the planner and the controller run lock-step on it (references paired by exact stamp).
    ``timing='realtime'``: planner and controller on the wall clock (reference interpolation).
    ``can``: (interface, channel) of CiA 402 drives over CANopen instead of the board link (the
    emulator, with ``udp_multicast``, on a UDP port of this run's domain).  ``on_start`` is called
    once the path has started (a fault injection begins there).  A fault or an e-stop the bridge
    latches ends the run: :class:`BridgeStopped`, once the arm's stop is over.
    """
    if timing not in ('board', 'realtime'):
        raise ValueError(f"timing must be 'board' or 'realtime', got '{timing}'")
    ref = scenario.plan(model)
    log_dir = Path(log_dir) if log_dir else bag.parent / f'{bag.name}.logs'
    log_dir.mkdir(parents=True, exist_ok=True)
    bridge, board_specs = dict(bridge or {}), []
    if can is not None:
        bridge, board_specs = _canopen_fake_hardware(
            scenario, model, ref.theta[0], log_dir, domain_id, can, bridge, emulator_args, timing
        )
    elif emulator_args is not None:
        bridge, board_specs = _board_fake_hardware(
            scenario, ref.theta[0], log_dir, board, bridge, emulator_args, timing
        )
    specs = [recorder_spec(bag)] + ([live_view_spec(*live)] if live else [])
    specs += _control_nodes(scenario, model, ref, board, can, bridge, timing)
    specs[0].params['allowed_publishers'] = sorted(expected_nodes(specs))  # the recorder's
    specs[0].params['run_description'] = scenario.description_json(plant='hardware')
    timeout = timeout or (60.0 + 3.0 * ref.duration)
    watch = GraphWatch(domain_id, diagnostics=True)
    try:
        services = _Services(watch, scenario.name)
        with (
            NodeGroup(board_specs, domain_id=domain_id, log_dir=log_dir) as board_group,
            _board_ready(board_group, scenario.name, board),
            NodeGroup(specs, domain_id=domain_id, log_dir=log_dir) as group,
        ):
            _wait_until_wired(watch, group, scenario.name, board, timing)
            _start_path(services, watch, on_start)
            _follow_path(watch, group, expected_nodes(specs), scenario.name, domain_id, timeout)
            values = _stop(services, watch, group, scenario.name)
    finally:
        watch.close()
    return load_bag(bag, name=scenario.name, sample_time=model.sample_time), values
