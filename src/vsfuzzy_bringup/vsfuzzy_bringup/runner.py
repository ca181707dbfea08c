"""
The experiment runner: a scenario's nodes started as separate processes, and the bag read back.

:func:`run_over_dds` starts the simulator, the planner, the controller and the recorder as separate
processes on a private ROS_DOMAIN_ID, in lock-step, and loads the bag.  It gives a
:class:`~vsfuzzy_analysis.runs.Run` with the arrays
:func:`vsfuzzy_scenarios.in_process.run_in_process` gives, so their metrics can be compared
exactly.  The processes are the installed executables (``record`` and ``live_view`` are
vsfuzzy_experiments').  What every run shares — the recorder's and the live view's processes, the
matching before sample 0, the watch for strangers — is here too; the real-time run through the
hardware bridge is :mod:`vsfuzzy_bringup.hardware`.

A lock-step run starts (the runner calls ``sim/start``) only once every node of it holds the
subscriptions it needs (:data:`RUN_SUBSCRIPTIONS`) and every writer and reader of the run has
*matched* every reader and writer of its topic in the run, as each node reports it
(``~/matched_endpoints``): a reliable writer sends a sample only to the readers it has matched
when it writes, so a reader matched a moment late (a recorder on a loaded host) misses the first
samples for good.  Whatever the load, sample 0 reaches everyone.
"""

from __future__ import annotations

from collections import Counter
import os
from pathlib import Path
import sys
import time
from typing import Callable, Mapping

from scara_model import ScaraModel
from vsfuzzy_analysis.runs import load_bag, Run
from vsfuzzy_ros.processes import apply_network_defaults, NodeGroup, NodeSpec
from vsfuzzy_scenarios.scenario import Scenario

from .watch import GraphWatch

__all__ = [
    'run_over_dds',
    'recorder_spec',
    'live_view_spec',
    'RUN_SUBSCRIPTIONS',
    'unmatched',
    'wait_until_matched',
    'expected_nodes',
    'check_no_strangers',
    'stderr_progress',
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


def _lockstep_nodes(
    scenario: Scenario,
    ref,
    bag: Path,
    *,
    compress: bool,
    discovery: str | None,
    prefixes: Mapping[str, tuple[str, ...]] | None,
    wait_for_viewer: bool,
    live: tuple[str, int] | None,
    live_rate: float,
) -> list[NodeSpec]:
    """Return a lock-step run's processes: (the live view,) recorder, controller, planner, sim."""
    across = (
        apply_network_defaults(dict(os.environ), discovery).get('ROS_AUTOMATIC_DISCOVERY_RANGE')
        != 'LOCALHOST'
    )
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
    recorder = next(s for s in specs if s.name == 'recorder')
    recorder.params['allowed_publishers'] = sorted(expected_nodes(specs))
    recorder.params['run_description'] = scenario.description_json(plant='sim')
    return specs


class _Progress:
    """Says how far the sim is along the path, once per sample it reports."""

    def __init__(self, progress, name: str, sample_time: float, duration: float) -> None:
        self.progress, self.name, self.T, self.duration = progress, name, sample_time, duration
        self.shown = -1

    def update(self, watch: GraphWatch) -> None:
        if self.progress is None or watch.status is None or watch.status.sample == self.shown:
            return
        self.shown = watch.status.sample
        self.progress(f'{self.name}: {self.shown * self.T:5.2f} / {self.duration:.2f} s planned')


def _check_nodes_alive(group: NodeGroup, name: str) -> None:
    """Raise when a node other than the sim failed (the sim's exit ends the run)."""
    for process, proc in group.procs.items():
        if process != 'sim' and proc.returncode not in (None, 0):
            raise RuntimeError(
                f'{name}: node {process} failed (exit code {proc.returncode}); its log '
                f'({proc.log_path}):\n{proc.tail()}'
            )


def _follow_lockstep(
    watch: GraphWatch,
    group: NodeGroup,
    expected,
    name: str,
    domain_id: int,
    *,
    deadline: float,
    timeout: float,
    viewer_wait: float | None,
    started: float,
    progress,
    report: _Progress,
) -> int | None:
    """
    Return the sim's exit code once it ended, or None once the planner is long done.

    ``viewer_wait``: the seconds a sim waiting for a live view client is given before it starts
    without one (None: it does not wait).
    """
    done_at = None
    while True:
        watch.spin(0.2)
        check_no_strangers(watch, expected, name, domain_id)
        if viewer_wait is not None and time.monotonic() - started > viewer_wait:
            _start_without_viewer(watch, name, viewer_wait, progress)
            viewer_wait = None
        code = group['sim'].returncode
        if code is not None:
            return code
        _check_nodes_alive(group, name)
        now = time.monotonic()
        if watch.planner_done():
            # The whole path is streamed and the sim ends at its last sample.  A teardown of
            # rclpy / Fast DDS that hangs (seen here once, for a minute) must not hold the
            # experiment up: after a grace period the group is stopped (SIGINT, SIGTERM,
            # SIGKILL) and the bag, checked below, decides whether the run is complete.
            done_at = done_at or now
            if now - done_at > SIM_EXIT_GRACE:
                return None
        if now > deadline:
            raise TimeoutError(
                f'{name}: the simulator did not finish within {timeout:.0f} s; '
                f'its log:\n{group["sim"].tail()}'
            )
        report.update(watch)


def _wait_for_planner_exit(group: NodeGroup, timeout: float = 15.0) -> None:
    """
    Give the planner the time to end by itself.

    It ends once every reliable subscriber — the recorder too — has acknowledged its last
    reference: a recorder across a lossy link (still repairing the last datagrams) would be
    stopped short of the end otherwise.
    """
    end = time.monotonic() + timeout
    while group['planner'].returncode is None and time.monotonic() < end:
        time.sleep(0.05)


def _check_recorder(codes: Mapping[str, int | None], group: NodeGroup, bag: Path, name: str):
    """Raise when the recorder failed: what it flushed stays readable, and is incomplete."""
    if codes.get('recorder') in (0, None):
        return
    try:
        why = group['recorder'].tail(3)
    except OSError:  # its log is on the disk that failed
        why = ''
    raise RuntimeError(
        f'{name}: the recorder failed (exit code {codes["recorder"]}); what it '
        f'flushed stays readable in {bag} (scripts/analyse reports it incomplete)'
        + (f':\n{why}' if why else '')
    )


def _load_whole(bag: Path, scenario: Scenario, model: ScaraModel, ref) -> Run:
    """Return the run from its bag, with every sample of the path paired (RuntimeError else)."""
    run = load_bag(bag, name=scenario.name, sample_time=model.sample_time)
    if run.samples != ref.samples:
        raise RuntimeError(
            f'{scenario.name}: the bag holds {run.samples} paired samples, the path '
            f'{ref.samples}: samples were lost or not paired'
        )
    return run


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
    # The controller and the recorder; a live view only subscribes while a client watches, so it
    # is waited for only when asked to (and released after live_wait).
    wait_for_viewer = bool(live) and live_wait > 0.0
    specs = _lockstep_nodes(
        scenario,
        ref,
        bag,
        compress=compress,
        discovery=discovery,
        prefixes=prefixes,
        wait_for_viewer=wait_for_viewer,
        live=live,
        live_rate=live_rate,
    )
    log_dir = Path(log_dir) if log_dir else bag.parent / f'{bag.name}.logs'
    timeout = timeout or (60.0 + 2.0 * duration * (1.0 + (1.0 / live_rate if live_rate else 0.0)))
    t0 = time.monotonic()
    expected = expected_nodes(specs)
    # The watch first: a stranger already on the domain is discovered while the nodes start, before
    # sample 0.
    with (
        GraphWatch(domain_id, discovery=discovery) as watch,
        NodeGroup(specs, domain_id=domain_id, log_dir=log_dir, discovery=discovery) as group,
    ):
        if not prefixes:
            _start_when_matched(watch, group, scenario.name)
        code = _follow_lockstep(
            watch,
            group,
            expected,
            scenario.name,
            domain_id,
            deadline=t0 + timeout + (live_wait if wait_for_viewer else 0.0),
            timeout=timeout,
            viewer_wait=live_wait if wait_for_viewer else None,
            started=t0,
            progress=progress,
            report=_Progress(progress, scenario.name, ref.sample_time, duration),
        )
        if code not in (None, 0):
            raise RuntimeError(
                f'{scenario.name}: the simulator failed (exit code {code}); its log:\n'
                f'{group["sim"].tail()}'
            )
        _wait_for_planner_exit(group)
        codes = group.stop()
    _check_recorder(codes, group, bag, scenario.name)
    return _load_whole(bag, scenario, model, ref)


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
