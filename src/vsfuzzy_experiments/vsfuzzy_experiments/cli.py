"""
The experiment commands behind scripts/experiment, scripts/demo and scripts/reproduce-paper.

python -m vsfuzzy_experiments.cli experiment SCENARIO [--controller C] [--payload P] [--speed MM_S]
python -m vsfuzzy_experiments.cli demo
python -m vsfuzzy_experiments.cli reproduce [--dds]
"""

from __future__ import annotations

import argparse
from datetime import datetime
import os
from pathlib import Path
import signal
import sys
import time

from scara_cia402.bus import UDP_MULTICAST_GROUP
from scara_model import load_model
from vsfuzzy_analysis.metrics import compute_metrics
from vsfuzzy_analysis.report import lap_table, run_sections, text_table, write_report
from vsfuzzy_bag.live_options import add_live_options
from vsfuzzy_bringup.runner import run_over_dds, stderr_progress
from vsfuzzy_params.cli import host_port, number
from vsfuzzy_ros.domains import DomainBusy, DomainLease, lease_domain
from vsfuzzy_ros.entry import exit_on_signals, signal_exit_code
from vsfuzzy_ros.processes import DISCOVERY
from vsfuzzy_scenarios.in_process import run_in_process
from vsfuzzy_scenarios.scenario import Scenario, ScenarioError

CONTROLLERS = ('vsfuzzy', 'fuzzy_pd', 'pid')


def private_domain() -> DomainLease:
    """
    Lease a ROS domain for one command's runs, for as long as it lives.

    VSFUZZY_DOMAIN (refused when another run holds it), else a free one at random, never the
    user's own ROS_DOMAIN_ID.  Two runs on one machine never share a domain.
    """
    wanted = os.environ.get('VSFUZZY_DOMAIN')
    own = os.environ.get('ROS_DOMAIN_ID', '')
    try:
        return lease_domain(
            int(wanted) if wanted else None,
            avoid=[int(own)] if own.isdigit() else [],
            seed=os.getpid() ^ time.time_ns(),
        )
    except ValueError as exc:
        raise ScenarioError(f'VSFUZZY_DOMAIN={wanted!r}: {exc}') from None
    except DomainBusy as exc:
        raise RuntimeError(
            f'{exc}: choose another VSFUZZY_DOMAIN, or unset it to get a free one'
        ) from None


def new_run_dir(root: Path, name: str) -> Path:
    """
    Create and return a new output folder ``root/name-<time>`` (``-2``, ``-3``... if taken).

    Never an existing one: two runs started in the same second get two folders.
    """
    root.mkdir(parents=True, exist_ok=True)
    base = f'{name}-{stamp()}'
    for n in range(1, 1000):
        path = root / (base if n == 1 else f'{base}-{n}')
        try:
            path.mkdir()
            return path
        except FileExistsError:
            continue
    raise RuntimeError(f'cannot create a new output folder under {root}')


def default_bag_root() -> Path:
    root = os.environ.get('VSFUZZY_BAGS')
    return Path(root) if root else Path.cwd() / 'bags'


def stamp() -> str:
    return datetime.now().strftime('%Y%m%d-%H%M%S')


def run_one(
    scenario: Scenario,
    model,
    *,
    dds: bool,
    bag_dir: Path,
    domain: int,
    discovery: str | None = None,
    live: tuple[str, int] | None = None,
    live_rate: float = 0.0,
    live_wait: float = 0.0,
):
    """One run, over DDS into a bag (with progress) or in-process."""
    if not dds:
        return run_in_process(scenario, model)
    bag = bag_dir / scenario.name
    t0 = time.monotonic()
    run = run_over_dds(
        scenario,
        model,
        bag,
        domain_id=domain,
        progress=stderr_progress,
        discovery=discovery,
        live=live,
        live_rate=live_rate,
        live_wait=live_wait,
    )
    print(
        f'\r  {scenario.name}: done in {time.monotonic() - t0:.1f} s, bag {bag}' + ' ' * 20,
        file=sys.stderr,
        flush=True,
    )
    return run


def compare(runs, model, out_dir: Path, title: str, intro: str = '') -> str:
    metrics = [compute_metrics(r, model) for r in runs]
    out_dir.mkdir(parents=True, exist_ok=True)
    sections = run_sections(runs, metrics, model, out_dir, title)
    paths = write_report(out_dir, title, sections, metrics, intro)
    laps = lap_table(metrics)
    text = text_table(sections[0][2]) + (f'\n\n{text_table(laps)}' if laps else '')
    return f'{text}\n\nreport: {paths["html"]}'


# ---- commands
# -------------------------------------------------------------------------------------


def live_option(options) -> tuple[str, int] | None:
    """Return (host, port) of the live view the options ask for, and say how to open it."""
    if not options.live:
        return None
    host, port = options.live_host, options.live_port
    wait = getattr(options, 'live_wait', 0.0)
    print(
        f'live view: ws://{host}:{port} (Foxglove: open connection; layout '
        'share/vsfuzzy_live/config/foxglove_layout.json)'
        + (f'; each run waits up to {wait:g} s for it to connect' if wait else ''),
        file=sys.stderr,
    )
    return host, port


def _scenario_of(options, model):
    """Return the scenario the experiment command's options ask for, checked."""
    scenario = Scenario.load(options.scenario).with_overrides(
        controller=options.controller,
        payload=options.payload,
        speed_mm_s=options.speed,
        quantise=False if options.no_quantise else None,
    )
    if options.tuned is not None:
        from vsfuzzy_scenarios.scenario import tuned_params_file

        law = options.tuned or scenario.controller_name
        scenario = scenario.with_controller_params(tuned_params_file(law))
        scenario.name = f'{scenario.name}_tuned'
    if options.controller_params:
        scenario = scenario.with_controller_params(options.controller_params)
    scenario.name = f'{scenario.name}_{scenario.controller_name}'
    scenario.check(model)
    return scenario


def _can_bus(options) -> str | None:
    """Return the CAN bus INTERFACE:CHANNEL of a CANopen run, None for the board link."""
    if options.backend != 'canopen':
        return None
    bus = options.can or f'udp_multicast:{UDP_MULTICAST_GROUP}'
    if ':' not in bus:
        raise ScenarioError(f'--can {bus}: INTERFACE:CHANNEL, e.g. socketcan:can0')
    return bus


def _print_bus_health(diag: dict, bus: str | None) -> None:
    """Print the bus's health over the run, from the bridge's last diagnostics."""
    if bus is None:
        print(
            f'link: {diag.get("frames_good")} good / {diag.get("frames_bad")} bad frames, '
            f'round trip {diag.get("rtt_median_ms")} ms median, watchdog trips '
            f'{diag.get("watchdog_trips")}'
        )
    else:
        print(
            f'CANopen: {diag.get("can_samples")} samples of {diag.get("can_syncs")} SYNCs, '
            f'incomplete {diag.get("can_incomplete_samples")}, bad frames '
            f'{diag.get("can_bad_frames")}, EMCY {diag.get("can_emcy")}, late cycles '
            f'{diag.get("late_cycles")}, watchdog trips {diag.get("watchdog_trips")}'
        )


def _hardware_experiment(options, scenario, model, domain: int, out: Path, live):
    """Return the scenario run through the hardware bridge, with the bus's health printed."""
    from vsfuzzy_bringup.hardware import run_on_hardware

    host, port = options.board
    bus = _can_bus(options)
    where = f'{host}:{port}' if bus is None else f'CiA 402 drives on {bus}'
    print(
        f'{scenario.name}: real time through the hardware bridge to {where}'
        f'{" (device emulator)" if options.emulate else ""}, domain {domain}; output {out}',
        file=sys.stderr,
    )
    run, diag = run_on_hardware(
        scenario,
        model,
        out / scenario.name,
        domain_id=domain,
        board=(host, int(port)),
        emulator_args=() if options.emulate else None,
        timing='realtime' if options.wall_clock else 'board',
        live=live,
        can=None if bus is None else tuple(bus.split(':', 1)),
    )
    run.theta_true = None
    _print_bus_health(diag, bus)
    return run


def cmd_experiment(options) -> int:
    model = load_model()
    scenario = _scenario_of(options, model)
    if options.live and options.in_process:
        raise ScenarioError('--live shows a run over DDS: drop --in-process')
    live = live_option(options)
    lease = private_domain()
    domain = lease.id
    out = new_run_dir(options.out or default_bag_root(), scenario.name)
    if options.hardware:
        run = _hardware_experiment(options, scenario, model, domain, out, live)
        print(compare([run], model, out / 'report', scenario.name))
        return verdict([run])
    print(
        f'{scenario.name}: '
        f'{"in-process" if options.in_process else f"4 processes over DDS, domain {domain}"}'
        f'; output {out}',
        file=sys.stderr,
    )
    run = run_one(
        scenario,
        model,
        dds=not options.in_process,
        bag_dir=out,
        domain=domain,
        discovery=options.discovery,
        live=live,
        live_rate=options.live_rate,
        live_wait=options.live_wait,
    )
    print(compare([run], model, out / 'report', scenario.name))
    return verdict([run])


def verdict(runs) -> int:
    """
    Check each run's bag as ``analyse`` does: 0 when all are complete and clean, else 3.

    The reasons are printed (incomplete, lossy, timing gaps, strangers' messages).
    """
    from vsfuzzy_analysis.runs import bag_problems

    bad = 0
    for run in runs:
        problems = bag_problems(run)
        if problems:
            bad += 1
            print(
                f'\n{run.name}: the bag is not a complete, clean record (exit 3):', file=sys.stderr
            )
            for p in problems:
                print(f'  - {p}', file=sys.stderr)
    return 3 if bad else 0


def demo_scenarios() -> list[Scenario]:
    """
    Return the demo's runs of the 200 mm/s square, each once, named for what it is.

    The two fuzzy laws with the paper's Table 1 scaling, the proposed law tuned without and with
    the model's feedforward, and the tuned PID baseline (config/tuned/pid.yaml; the PID's
    defaults are the gains of an earlier tuning, the paper reproduction's baseline).
    """
    from vsfuzzy_scenarios.scenario import tuned_params_file

    base = Scenario.load('square_200')
    scenarios = [
        base.with_overrides(controller=c, name=f'square_200_{c}_table1')
        for c in ('vsfuzzy', 'fuzzy_pd')
    ]
    for tuned, name in (
        ('vsfuzzy', 'square_200_vsfuzzy_tuned'),
        ('vsfuzzy-feedforward', 'square_200_vsfuzzy_tuned_feedforward'),
        ('pid', 'square_200_pid_tuned'),
    ):
        try:
            scenario = base.with_controller_params(tuned_params_file(tuned))
        except ScenarioError as exc:
            print(f'  (no tuned {tuned}: {exc})', file=sys.stderr)
            continue
        scenario.name = name
        scenarios.append(scenario)
    return scenarios


def cmd_demo(options) -> int:
    """
    Return the README's main job.

    The 200 mm/s square with the paper-scaled fuzzy laws, the tuned proposed law and the tuned PID
    baseline, over DDS, compared.
    """
    model = load_model()
    lease = private_domain()
    domain = lease.id
    out = new_run_dir(options.out or default_bag_root(), 'demo')
    live = live_option(options)
    t0 = time.monotonic()
    scenarios = demo_scenarios()
    print(
        'demo: the 200 mm/s square with vsfuzzy and fuzzy_pd (Table 1 scaling), tuned vsfuzzy '
        'without and with feedforward, and the tuned PID baseline; each run = simulator, planner, '
        f'controller and recorder as separate processes over DDS (domain {domain}), lock-step.\n'
        f'bags and report under {out}',
        file=sys.stderr,
    )
    runs = [
        run_one(
            scenario,
            model,
            dds=True,
            bag_dir=out,
            domain=domain,
            live=live,
            live_rate=options.live_rate,
            live_wait=options.live_wait,
        )
        for scenario in scenarios
    ]
    print()
    print(
        compare(
            runs,
            model,
            out / 'report',
            'Demo: 200 mm/s square, paper-scaled and tuned controllers',
            'Each run recorded to an MCAP bag beside this report; analyse again with '
            'scripts/analyse BAG...  The best value of each column is marked (*, bold).',
        )
    )
    print(f'\ndemo finished in {time.monotonic() - t0:.0f} s')
    return verdict(runs)


def cmd_figure(options) -> int:
    """Draw the README's picture: the demo's runs (in-process: the same numbers as over DDS)."""
    from vsfuzzy_analysis.report import plot_demo

    model = load_model()
    runs = [run_in_process(s, model) for s in demo_scenarios()]
    options.output.parent.mkdir(parents=True, exist_ok=True)
    plot_demo(runs, model, options.output)
    print(f'wrote {options.output}')
    return 0


def cmd_reproduce(options) -> int:
    from .paper import reproduce

    lease = private_domain()
    out = new_run_dir(options.out or default_bag_root(), 'paper')
    return reproduce(out, dds=options.dds, domain=lease.id)


# The installed executable of each command (`ros2 run vsfuzzy_experiments EXECUTABLE`).
EXECUTABLES = {
    'experiment': 'experiment',
    'demo': 'demo',
    'figure': 'figure',
    'reproduce': 'reproduce_paper',
}


class _Commands:
    """Subcommands whose usage line names the executable a user runs."""

    def __init__(self, parser: argparse.ArgumentParser, prog: str, installed: bool) -> None:
        self.sub = parser.add_subparsers(dest='command', required=True)
        self.prog, self.installed = prog, installed

    def add_parser(self, name: str, **kw) -> argparse.ArgumentParser:
        if self.installed:
            kw['prog'] = f'{self.prog} {EXECUTABLES[name]}'
        return self.sub.add_parser(name, **kw)


def _add_hardware_options(p: argparse.ArgumentParser) -> None:
    """Add the options of a run through the hardware bridge to the experiment command."""
    p.add_argument(
        '--hardware',
        action='store_true',
        help='real time through the hardware bridge (planner, controller, bridge, recorder)',
    )
    p.add_argument(
        '--board',
        type=host_port,
        default=('127.0.0.1', 9750),
        metavar='HOST:PORT',
        help='the I/O board (UDP), default 127.0.0.1:9750',
    )
    p.add_argument(
        '--emulate', action='store_true', help='with --hardware: start the device emulator'
    )
    p.add_argument(
        '--backend',
        choices=('link', 'canopen'),
        default='link',
        help="with --hardware: the I/O board's link (default) or CiA 402 drives over CANopen",
    )
    p.add_argument(
        '--can',
        default=None,
        metavar='INTERFACE:CHANNEL',
        help='with --backend canopen: the bus, e.g. socketcan:can0 (default with --emulate: '
        'udp_multicast between the processes, a UDP port of this run)',
    )
    p.add_argument(
        '--wall-clock',
        action='store_true',
        help='with --hardware: planner and controller on the wall clock instead of following '
        "the board's /clock",
    )


def _add_experiment(sub: _Commands) -> None:
    """Add the experiment command: one scenario."""
    p = sub.add_parser('experiment', help='run one scenario')
    p.add_argument('scenario', help='scenario name (config/scenarios) or YAML file')
    p.add_argument('--controller', choices=CONTROLLERS)
    p.add_argument('--payload', help="'none', 'paper' (3.76 kg, 0.012 kg m^2) or a mass in kg")
    p.add_argument(
        '--controller-params',
        metavar='FILE',
        help="a controller --params-file merged over the scenario's controller block",
    )
    p.add_argument(
        '--tuned',
        nargs='?',
        const='',
        default=None,
        metavar='NAME',
        help='the shipped tuned configuration of the controller (or NAME: vsfuzzy, '
        "vsfuzzy_soft, fuzzy_pd, pid, each also as NAME-feedforward: tuned with the model's "
        'feedforward) from share/vsfuzzy_controller/config/tuned',
    )
    p.add_argument(
        '--speed',
        type=number(0.0, 10000.0, lo_exclusive=True),
        metavar='MM_S',
        help='LSPB cruise speed [mm/s], in (0, 10000]; the path must also respect the motors',
    )
    p.add_argument(
        '--no-quantise', action='store_true', help='report exact positions (no resolver counts)'
    )
    p.add_argument('--in-process', action='store_true', help='no DDS: the three cores in one loop')
    _add_hardware_options(p)
    p.add_argument(
        '--discovery',
        choices=DISCOVERY,
        help='DDS discovery range of the nodes (default: '
        'your ROS_AUTOMATIC_DISCOVERY_RANGE / ROS_STATIC_PEERS, else localhost)',
    )
    p.add_argument('--out', type=Path, help='output root (default: ./bags or $VSFUZZY_BAGS)')
    add_live_options(p, rate=True)
    p.set_defaults(func=cmd_experiment)


def _add_demo(sub: _Commands) -> None:
    """Add the demo command: the README's main job."""
    p = sub.add_parser('demo', help='the 200 mm/s square with the paper-scaled and tuned laws')
    p.add_argument('--out', type=Path)
    add_live_options(p, rate=True)
    p.set_defaults(func=cmd_demo)


def _add_figure(sub: _Commands) -> None:
    """Add the figure command: the README's picture."""
    p = sub.add_parser('figure', help="the README's picture of the demo's runs (in-process)")
    p.add_argument(
        '-o',
        '--output',
        type=Path,
        default=Path('docs/images/demo_square.png'),
        help='PNG to write (default docs/images/demo_square.png)',
    )
    p.set_defaults(func=cmd_figure)


def _add_reproduce(sub: _Commands) -> None:
    """Add the reproduce command: the paper's experiments."""
    p = sub.add_parser('reproduce', help="the paper's experiments and a report beside its numbers")
    p.add_argument('--out', type=Path)
    p.add_argument(
        '--dds', action='store_true', help='run the polygon experiments over DDS (slower)'
    )
    p.set_defaults(func=cmd_reproduce)


def _run(options) -> int:
    """Run the command; an error is one line and its exit code (README: exit codes)."""
    try:
        return options.func(options)
    except ScenarioError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM / SIGHUP (vsfuzzy_ros.entry)
        code = signal_exit_code(exc)
        print(
            f'\ninterrupted ({signal.Signals(code - 128).name}): every node stopped, the bags '
            f'closed; exit code {code}',
            file=sys.stderr,
        )
        return code
    except (RuntimeError, TimeoutError) as exc:
        print(f'\nerror: {exc}', file=sys.stderr)
        return 1
    except OSError as exc:  # a full disk, a folder that cannot be written
        where = f' ({exc.filename})' if exc.filename else ''
        print(f'\nerror: {exc.strerror or exc}{where}', file=sys.stderr)
        return 1


def main(
    args=None, prog: str = 'python -m vsfuzzy_experiments.cli', installed: bool = False
) -> int:
    parser = argparse.ArgumentParser(prog=prog)
    sub = _Commands(parser, prog, installed)
    for add in (_add_experiment, _add_demo, _add_figure, _add_reproduce):
        add(sub)
    return _run(parser.parse_args(sys.argv[1:] if args is None else args))


def _entry_point(command: str) -> int:
    return main([command, *sys.argv[1:]], prog='ros2 run vsfuzzy_experiments', installed=True)


def experiment_main() -> int:
    """Run ``ros2 run vsfuzzy_experiments experiment SCENARIO ...`` (scripts/experiment)."""
    return _entry_point('experiment')


def demo_main() -> int:
    """Run ``ros2 run vsfuzzy_experiments demo`` (scripts/demo)."""
    return _entry_point('demo')


def figure_main() -> int:
    """Run ``ros2 run vsfuzzy_experiments figure`` (scripts/figure)."""
    return _entry_point('figure')


def reproduce_main() -> int:
    """Run ``ros2 run vsfuzzy_experiments reproduce_paper`` (scripts/reproduce-paper)."""
    return _entry_point('reproduce')


if __name__ == '__main__':
    with exit_on_signals():
        raise SystemExit(main())
