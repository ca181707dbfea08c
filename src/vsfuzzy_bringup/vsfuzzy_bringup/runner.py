"""
The experiment runner: a scenario's nodes started as separate processes, and the bag read back.

:func:`run_over_dds` starts the simulator, the planner, the controller and the recorder as separate
processes on a private ROS_DOMAIN_ID, in lock-step, and loads the bag; :func:`run_on_hardware`
starts the planner, the controller, the hardware bridge (and the device emulator) and the recorder
in real time.  Both give a :class:`~vsfuzzy_analysis.runs.Run` with the arrays
:func:`vsfuzzy_scenarios.in_process.run_in_process` gives, so their metrics can be compared
exactly.  The processes are the installed executables (``record`` and ``live_view`` are
vsfuzzy_experiments').

A lock-step run starts (the runner calls ``sim/start``) only once every node of it holds the
subscriptions it needs (:data:`RUN_SUBSCRIPTIONS`) and every writer and reader of the run has
*matched* every reader and writer of its topic in the run, as each node reports it
(``~/matched_endpoints``): a reliable writer sends a sample only to the readers it has matched
when it writes, so a reader matched a moment late (a recorder on a loaded host) misses the first
samples for good.  Whatever the load, sample 0 reaches everyone.
"""

from __future__ import annotations

from collections import Counter
import contextlib
import os
from pathlib import Path
import sys
import time
from typing import Any, Callable, Mapping

import numpy as np
from scara_cia402.bus import udp_bus_port
from scara_model import ScaraModel
from vsfuzzy_analysis.runs import load_bag, Run
from vsfuzzy_ros.processes import apply_network_defaults, NodeGroup, NodeSpec
from vsfuzzy_scenarios.scenario import Scenario

from .watch import GraphWatch

__all__ = [
    'run_on_hardware',
    'BridgeStopped',
    'run_over_dds',
    'recorder_spec',
    'live_view_spec',
]


def live_view_spec(host: str = '127.0.0.1', port: int = 8765) -> NodeSpec:
    """Return the live view (Foxglove WebSocket server) as a process."""
    return NodeSpec(
        'live_view', 'vsfuzzy_experiments', 'live_view', {}, ('--host', host, '--port', str(port))
    )


def recorder_spec(
    bag: Path, *, sim_time: bool = False, compress: bool = False, topics: tuple = ()
) -> NodeSpec:
    """Return the recorder as a process: every experiment topic (or ``topics``) to ``bag``."""
    params = {'use_sim_time': True} if sim_time else {}
    options = ('-o', str(bag), *(('--compress',) if compress else ()), *topics)
    return NodeSpec('recorder', 'vsfuzzy_experiments', 'record', params, options)


# s the sim may take to exit after the planner reported DONE (its last sample is 5 ms later).
SIM_EXIT_GRACE = 10.0


def _start_without_viewer(watch: GraphWatch, name: str, waited: float, progress) -> None:
    """Let a sim that waits for a live view client start without one (unless one came)."""
    from vsfuzzy_bag.live_options import watched

    if watched(watch.node):
        return
    if progress is not None:
        progress(f'no live view client within {waited:g} s: starting without')
    refused = watch.set_parameters('sim', {'min_state_subscribers': 2})
    if refused:
        raise RuntimeError(f'{name}: {"; ".join(refused)}')


def run_over_dds(
    scenario: Scenario,
    model: ScaraModel,
    bag: Path,
    *,
    domain_id: int,
    log_dir: Path | None = None,
    progress: Callable[[str], None] | None = None,
    timeout: float | None = None,
    compress: bool = False,
    discovery: str | None = None,
    prefixes: Mapping[str, tuple[str, ...]] | None = None,
    live: tuple[str, int] | None = None,
    live_rate: float = 0.0,
    live_wait: float = 0.0,
) -> Run:
    """
    Return the scenario as four processes over DDS in lock-step.

    Recorded to ``bag`` and loaded back.

    ``discovery``: 'localhost' or 'subnet' (default: the user's ROS_AUTOMATIC_DISCOVERY_RANGE, else
    localhost).  ``prefixes``: a command per node name to run it under (e.g. ``ip netns exec
    HOST``, to place the nodes on two "hosts").  ``live``: (host, port) of a live view started
    beside the run (``ros2 run vsfuzzy_experiments live_view``); ``live_rate``: the run at most
    this many times real time (0: as fast as it goes), so a person can watch; ``live_wait``: sample
    0 waits until a client of the live view watches the arm (the live view then subscribes to
    joint_states), at most this many seconds, then the run starts without one.
    """
    ref = scenario.plan(model)
    duration = ref.samples * ref.sample_time
    across = (
        apply_network_defaults(dict(os.environ), discovery).get('ROS_AUTOMATIC_DISCOVERY_RANGE')
        != 'LOCALHOST'
    )
    # The controller and the recorder; a live view only subscribes while a client watches, so it
    # is waited for only when asked to (and released after live_wait).
    wait_for_viewer = bool(live) and live_wait > 0.0
    # Across hosts the recorder may see a remote writer a while after that writer saw it (discovery
    # datagrams lost on the way): give discovery longer to settle before sample 0.  So may the live
    # view (at nice +10), which drops what comes before it matched.
    sim = {
        **scenario.sim_parameters(ref),
        'min_state_subscribers': 3 if wait_for_viewer else 2,
        'min_clock_subscribers': 2,
        # sim/start once every node matched the others (_start_when_matched).  Nodes placed in
        # other network namespaces (``prefixes``) are out of the runner's reach: there the sim
        # starts by itself once its own writers and reader matched, after a settling delay.
        'autostart': bool(prefixes),
        'start_delay': 2.0 if across else (1.0 if wait_for_viewer else 0.0),
        'progress_interval': 1.0,
        'max_rate': float(live_rate),
    }
    planner = {
        **scenario.planner,
        'exit_when_done': True,
        'min_reference_subscribers': 2,
    }
    specs = [
        recorder_spec(bag, sim_time=True, compress=compress),
        NodeSpec('controller', 'vsfuzzy_controller', 'controller', scenario.controller),
        NodeSpec('planner', 'path_planner', 'planner', planner),
        NodeSpec('sim', 'scara_sim', 'sim', sim),
    ]
    if live:
        specs.insert(0, live_view_spec(*live))
    for spec in specs:
        spec.prefix = tuple((prefixes or {}).get(spec.name, ()))
    log_dir = Path(log_dir) if log_dir else bag.parent / f'{bag.name}.logs'
    timeout = timeout or (60.0 + 2.0 * duration * (1.0 + (1.0 / live_rate if live_rate else 0.0)))
    t0 = time.monotonic()
    expected = expected_nodes(specs)
    recorder = next(s for s in specs if s.name == 'recorder')
    recorder.params['allowed_publishers'] = sorted(expected)
    recorder.params['run_description'] = scenario.description_json(plant='sim')
    # The watch first: a stranger already on the domain is discovered while the nodes start, before
    # sample 0.
    with (
        GraphWatch(domain_id, discovery=discovery) as watch,
        NodeGroup(specs, domain_id=domain_id, log_dir=log_dir, discovery=discovery) as group,
    ):
        if not prefixes:
            _start_when_matched(watch, group, scenario.name)
        deadline = t0 + timeout + (live_wait if wait_for_viewer else 0.0)
        shown = -1
        done_at = None
        while True:
            watch.spin(0.2)
            check_no_strangers(watch, expected, scenario.name, domain_id)
            if wait_for_viewer and time.monotonic() - t0 > live_wait:
                wait_for_viewer = False
                _start_without_viewer(watch, scenario.name, live_wait, progress)
            code = group['sim'].returncode
            if code is not None:
                break
            for name, proc in group.procs.items():
                if name != 'sim' and proc.returncode not in (None, 0):
                    raise RuntimeError(
                        f'{scenario.name}: node {name} failed (exit code '
                        f'{proc.returncode}); its log ({proc.log_path}):\n{proc.tail()}'
                    )
            now = time.monotonic()
            if watch.planner_done():
                # The whole path is streamed and the sim ends at its last sample.  A teardown of
                # rclpy / Fast DDS that hangs (seen here once, for a minute) must not hold the
                # experiment up: after a grace period the group is stopped (SIGINT, SIGTERM,
                # SIGKILL) and the bag, checked below, decides whether the run is complete.
                done_at = done_at or now
                if now - done_at > SIM_EXIT_GRACE:
                    break
            if now > deadline:
                raise TimeoutError(
                    f'{scenario.name}: the simulator did not finish within {timeout:.0f} s; '
                    f'its log:\n{group["sim"].tail()}'
                )
            if progress is not None and watch.status is not None and watch.status.sample != shown:
                shown = watch.status.sample
                progress(
                    f'{scenario.name}: {shown * ref.sample_time:5.2f} / {duration:.2f} s planned'
                )
        if code not in (None, 0):
            raise RuntimeError(
                f'{scenario.name}: the simulator failed (exit code {code}); its log:\n'
                f'{group["sim"].tail()}'
            )
        # The planner ends by itself once every reliable subscriber — the recorder too — has
        # acknowledged its last reference: wait for that, or a recorder across a lossy link (still
        # repairing the last datagrams) would be stopped short of the end.
        end = time.monotonic() + 15.0
        while group['planner'].returncode is None and time.monotonic() < end:
            time.sleep(0.05)
        codes = group.stop()
    if codes.get('recorder') not in (0, None):
        try:
            why = group['recorder'].tail(3)
        except OSError:  # its log is on the disk that failed
            why = ''
        raise RuntimeError(
            f'{scenario.name}: the recorder failed (exit code {codes["recorder"]}); what it '
            f'flushed stays readable in {bag} (scripts/analyse reports it incomplete)'
            + (f':\n{why}' if why else '')
        )
    run = load_bag(bag, name=scenario.name, sample_time=model.sample_time)
    if run.samples != ref.samples:
        raise RuntimeError(
            f'{scenario.name}: the bag holds {run.samples} paired samples, the path '
            f'{ref.samples}: samples were lost or not paired'
        )
    return run


# The subscriptions each process of a lock-step run holds before sample 0 (the others' endpoints
# exist from their start; the planner subscribes to /clock once its references are matched).
RUN_SUBSCRIPTIONS = {
    'controller': ('/joint_states', '/joint_reference'),
    'planner': ('/clock',),
    'sim': ('/joint_commands',),
    'recorder': (
        '/joint_states',
        '/joint_reference',
        '/joint_commands',
        '/controller_state',
        '/sim/true_joint_states',
    ),
}
HARDWARE_SUBSCRIPTIONS = {
    'controller': ('/joint_states', '/joint_reference'),
    'bridge': ('/joint_commands',),
    'recorder': RUN_SUBSCRIPTIONS['recorder'][:-1],  # no true states from a real arm
}
# s: below the sim's startup_timeout (60 s), so the runner names what is missing
MATCH_TIMEOUT = 45.0


def unmatched(reports: Mapping[str, dict], required=RUN_SUBSCRIPTIONS) -> list[str]:
    """
    Return what keeps a run from starting (empty: everything matched), from the nodes' reports.

    ``reports``: process name -> its ``~/matched_endpoints`` answer.  Every required subscription
    exists, every writer of a topic has matched as many readers as the run's nodes hold on that
    topic, and every reader as many writers (at least: a peer outside the run, like the runner's
    own reader of planner_status, only adds).
    """
    missing = [
        f'{name}: no subscription on {topic} yet'
        for name, topics in required.items()
        if name in reports
        for topic in topics
        if topic not in reports[name]['subscriptions']
    ]
    ends = {'publishers': {}, 'subscriptions': {}}
    for name, report in reports.items():
        for kind in ends:
            for topic, counts in report[kind].items():
                ends[kind].setdefault(topic, []).extend((name, n) for n in counts)
    for kind, peers, what in (
        ('publishers', 'subscriptions', 'readers'),
        ('subscriptions', 'publishers', 'writers'),
    ):
        for topic, endpoints in sorted(ends[kind].items()):
            wanted = len(ends[peers].get(topic, ()))
            missing += [
                f'{name}: {n} of {wanted} {what} matched on {topic}'
                for name, n in endpoints
                if n < wanted
            ]
    return missing


def _start_when_matched(watch: GraphWatch, group: NodeGroup, name: str) -> None:
    """Call ``sim/start`` once every node of the run has matched the others (RuntimeError else)."""
    wait_until_matched(watch, group, name)
    refused = _call_trigger(watch, 'sim/start')
    if refused:
        raise RuntimeError(f'{name}: sim/start: {refused}')


def wait_until_matched(
    watch: GraphWatch, group: NodeGroup, name: str, required=RUN_SUBSCRIPTIONS
) -> None:
    """Return once :func:`unmatched` finds nothing; RuntimeError naming what is missing else."""
    deadline = time.monotonic() + MATCH_TIMEOUT
    missing = ['no node answered ~/matched_endpoints yet']
    while time.monotonic() < deadline:
        for process, proc in group.procs.items():
            if proc.returncode is not None:
                raise RuntimeError(
                    f'{name}: node {process} ended before the run started (exit code '
                    f'{proc.returncode}); its log ({proc.log_path}):\n{proc.tail()}'
                )
        reports = {
            p: watch.matched_endpoints(PROCESS_NODES[p][0].lstrip('/')) for p in group.procs
        }
        silent = sorted(p for p, r in reports.items() if r is None)
        missing = [f'{p}: no answer to ~/matched_endpoints' for p in silent] or unmatched(
            reports, required
        )
        if not missing:
            return
        watch.spin(0.05)
    raise RuntimeError(
        f'{name}: the nodes did not all match each other within {MATCH_TIMEOUT:g} s: '
        + '; '.join(missing[:6])
    )


def _call_trigger(watch: GraphWatch, service: str, timeout: float = 10.0) -> str:
    """Call a std_srvs/Trigger service; returns '' on success, else the reason."""
    from std_srvs.srv import Trigger

    client = watch.node.create_client(Trigger, service)
    try:
        if not client.wait_for_service(timeout_sec=timeout):
            return f'no service within {timeout:g} s'
        future = client.call_async(Trigger.Request())
        if not watch.wait_for(future.done, timeout) or future.result() is None:
            return f'no answer within {timeout:g} s'
        result = future.result()
        return '' if result.success else result.message or 'refused'
    finally:
        watch.node.destroy_client(client)


# Nodes each process of a run creates (a process's extra nodes: the recorder's and the live view's
# never-spun subscription holders).
PROCESS_NODES = {
    'recorder': ('/recorder', '/recorder_sink'),
    'live_view': ('/live_view', '/live_view_sink'),
    'controller': ('/controller',),
    'planner': ('/planner',),
    'sim': ('/sim',),
    'bridge': ('/hardware_bridge',),
    'emulator': (),  # no ROS: the board's side of the link
}


def expected_nodes(specs) -> Counter:
    return Counter(name for spec in specs for name in PROCESS_NODES[spec.name])


# Each control topic has one writer in a run: a second one is another run's node (or a user's).
SINGLE_WRITER_TOPICS = {'/joint_states': 1, '/joint_reference': 1, '/joint_commands': 1}


def check_no_strangers(watch: GraphWatch, expected, name: str, domain_id: int) -> None:
    """Stop the run (RuntimeError) when a node it did not start is on its domain."""
    extra = watch.strangers(expected)
    if extra:
        raise RuntimeError(
            f'{name}: stopped: node(s) {", ".join(extra)} on ROS domain {domain_id} were not '
            'started by this run (another run, or a node of yours, on the same domain): its '
            'samples would mix with theirs'
        )
    writers = watch.extra_publishers(SINGLE_WRITER_TOPICS)
    if writers:
        raise RuntimeError(
            f'{name}: stopped: publishers this run did not start on ROS domain {domain_id} '
            f'({"; ".join(writers)}): another run, or a node of yours, on the same domain'
        )


def stderr_progress(line: str) -> None:
    print(f'\r  {line}', end='', file=sys.stderr, flush=True)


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
    node_timing = 'lockstep' if timing == 'board' else 'realtime'
    from std_srvs.srv import SetBool, Trigger

    ref = scenario.plan(model)
    log_dir = Path(log_dir) if log_dir else bag.parent / f'{bag.name}.logs'
    log_dir.mkdir(parents=True, exist_ok=True)
    specs = [recorder_spec(bag)] + ([live_view_spec(*live)] if live else [])
    bridge = dict(bridge or {})
    board_specs = []
    if can is not None:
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
        if emulator_args is not None:
            ready = log_dir / 'emulator.ready'
            ready.unlink(missing_ok=True)
            board_specs.append(
                NodeSpec(
                    'emulator',
                    'scara_fake_hardware',
                    'cia402_emulator',
                    {},
                    (
                        '--can-interface',
                        can[0],
                        '--can-channel',
                        can[1],
                        '--can-port',
                        str(port),
                        '--ready-file',
                        str(ready),
                        '--initial',
                        *map(str, ref.theta[0]),
                        '--payload-mass',
                        str(scenario.sim.get('payload_mass', 0.0)),
                        '--payload-inertia',
                        str(scenario.sim.get('payload_inertia', 0.0)),
                        *emulator_args,
                    ),
                )
            )
    elif emulator_args is not None:
        # A key of this run's own: this run's bridge can only pair with this run's emulator, never
        # with another run's board on the same address.
        from scara_board_link.keys import create_key

        if not bridge.get('key_file') and not bridge.get('allow_unauthenticated'):
            key = log_dir / 'board.key'
            key.unlink(missing_ok=True)
            create_key(key)
            bridge['key_file'] = str(key)
            emulator_args = ('--key-file', str(key), *emulator_args)
        ready = log_dir / 'emulator.ready'
        ready.unlink(missing_ok=True)
        emulator_args = ('--ready-file', str(ready), *emulator_args)
        payload = (
            str(scenario.sim.get('payload_mass', 0.0)),
            str(scenario.sim.get('payload_inertia', 0.0)),
        )
        board_specs.append(
            NodeSpec(
                'emulator',
                'scara_fake_hardware',
                'device_emulator',
                {},
                (
                    '--udp',
                    f'{board[0]}:{board[1]}',
                    '--initial',
                    *map(str, ref.theta[0]),
                    '--payload-mass',
                    payload[0],
                    '--payload-inertia',
                    payload[1],
                    # On the wall clock the board must keep wall time through host stalls
                    # (a real board's timer does); board-synchronous runs pause with it.
                    *(('--catch-up',) if timing == 'realtime' else ()),
                    *emulator_args,
                ),
            )
        )
    from scara_hardware.bridge_settings import speed_limits_for_path

    specs += [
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
    specs[0].params['allowed_publishers'] = sorted(expected_nodes(specs))  # the recorder's
    specs[0].params['run_description'] = scenario.description_json(plant='hardware')
    timeout = timeout or (60.0 + 3.0 * ref.duration)
    watch = GraphWatch(domain_id, diagnostics=True)
    # Every client exists before anything moves: creating endpoints mid-run sets off discovery
    # traffic that stalled the Python nodes for tens of ms here (and tripped the watchdog).
    clients = {
        'hardware_bridge/enable': watch.node.create_client(SetBool, 'hardware_bridge/enable'),
        'hardware_bridge/reset': watch.node.create_client(Trigger, 'hardware_bridge/reset'),
        'planner/start': watch.node.create_client(Trigger, 'planner/start'),
    }

    def call(name, request):
        client = clients[name]
        if not client.wait_for_service(timeout_sec=30.0):
            raise RuntimeError(f'{scenario.name}: service {name} did not appear')
        future = client.call_async(request)
        if not watch.wait_for(future.done, 10.0) or not future.result().success:
            raise RuntimeError(
                f'{scenario.name}: {name} failed: '
                f'{future.result().message if future.done() else "no answer"}'
            )

    # Discovered, from the graph: the bridge's joint_states and the references reach the
    # controller and the recorder, the controller's commands reach the bridge, and (board timing)
    # the board's /clock reaches the planner and the controller.
    def discovered() -> bool:
        def at_least(topic, publishers, subscribers):
            pubs, subs = watch.endpoints(topic)
            return pubs >= publishers and subs >= subscribers

        return (
            at_least('joint_states', 1, 2)
            and at_least('joint_reference', 1, 2)
            and at_least('joint_commands', 1, 1)
            and (timing != 'board' or at_least('/clock', 1, 2))
        )

    expected = expected_nodes(specs)
    try:
        with (
            NodeGroup(board_specs, domain_id=domain_id, log_dir=log_dir) as board_group,
            _board_ready(board_group, scenario.name, board),
            NodeGroup(specs, domain_id=domain_id, log_dir=log_dir) as group,
        ):
            if not watch.wait_for(
                lambda: (
                    watch.diagnostic_values().get('connected') == 'True'
                    or _board_refused(watch, scenario.name, board)
                ),
                30,
            ):
                raise RuntimeError(
                    f'{scenario.name}: the bridge reported no board link within 30 s:\n'
                    f'{group["bridge"].tail()}'
                )
            if not watch.wait_for(discovered, 30.0):
                raise RuntimeError(f'{scenario.name}: the nodes did not discover each other')
            # Matched too, before the arm moves: no reader misses the run's first samples.
            wait_until_matched(watch, group, scenario.name, HARDWARE_SUBSCRIPTIONS)
            # The start sequence of a drive: fault reset, then enable (what the start-up storm
            # of five processes on a busy host latched, e.g. a drive that missed the bridge's
            # heartbeat while nothing moved, is logged by the bridge and cleared here once).
            call('hardware_bridge/reset', Trigger.Request())
            watch.spin(0.2)  # the drives' fault reset takes SYNCs
            call('hardware_bridge/enable', SetBool.Request(data=True))
            watch.spin(0.5)  # holding the first pose under control
            call('planner/start', Trigger.Request())
            if on_start is not None:
                on_start()
            deadline = time.monotonic() + timeout
            while not watch.planner_done():
                check_no_strangers(watch, expected, scenario.name, domain_id)
                _check_not_taken_over(watch, scenario.name)
                _check_bridge_stopped(watch, scenario.name)
                for name, proc in group.procs.items():
                    if proc.returncode is not None:
                        raise RuntimeError(
                            f'{scenario.name}: node {name} ended (exit code {proc.returncode}):\n'
                            f'{proc.tail()}'
                        )
                if time.monotonic() > deadline:
                    raise TimeoutError(
                        f'{scenario.name}: the path did not complete within {timeout:.0f} s'
                    )
                watch.spin(0.1)
            # Outputs off before the graph goes down (stopping the controller first would rightly
            # trip the bridge's watchdog), then a last diagnostics message.
            call('hardware_bridge/enable', SetBool.Request(data=False))
            watch.diagnostics.clear()  # the bridge's next status (the controller has its own)
            watch.wait_for(lambda: bool(watch.diagnostic_values()), 5.0)
            group.stop()
            values = watch.diagnostic_values()
            _check_not_taken_over(watch, scenario.name)
    finally:
        watch.close()
    return load_bag(bag, name=scenario.name, sample_time=model.sample_time), values
