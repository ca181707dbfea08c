"""
Benchmarks that print their figures (scripts/bench).

Side by side in one run; medians and p99.

    scripts/bench [--only controller|plant|planner|latency|loop] [--calls 20000]
    scripts/bench --markdown docs/figures.md     # also the figures as a table, with the machine

controller  one control step for both joints: LUT vsfuzzy, direct-inference vsfuzzy, PID, and
            the same 27-rule controller in scikit-fuzzy and simpful (agreement with the
            project's inference)
plant       one 5 ms sample of the stick-slip plant (integration alone)
planner     planning + validating the 400 mm/s hexagon; CPU of the planner node streaming at
            200 Hz
latency     joint_states -> joint_commands through the controller node, another process
loop        closed loop sim + controller + planner over DDS in lock-step: real-time factor,
            per-sample round trip, EventsExecutor vs SingleThreadedExecutor
recorder    the bag writer alone (rosbags' own, the recorder's with every CRC: uncompressed,
            lz4, zstd), then the recorder under a flood of JointState messages on 5 topics
            per rate and compression: received / lost (target: 25k msg/s without loss)
loss        the lock-step square across two network namespaces, loss-free and with 2 % of the
            datagrams dropped both ways: real-time factors side by side, ISE identity (needs
            root)
feedforward the tuned laws with and without the model's inverse dynamics added (in-process): true
            ISE beside the exact floor of the reading
tracking    each shipped tuned law with feedforward on the training and held-out polygons, the
            model right and wrong (payload not in it, friction x1.3 / x0.7; two laps, the last
            on its own): true and measured ISE beside the exact floor, each controller option
            (resolver.unbiased, feedforward.interval, observer, identification) on and off, an
            option the controller lacks skipped and named
rt          a 5 ms loop of absolute deadlines without and with the real-time settings (SCHED_FIFO
            80, mlockall, frozen garbage collector), quiet and beside two CPU hogs: lateness
            p50 / p99 / p99.9 / max and involuntary context switches
canopen     the 200 mm/s square through the hardware bridge, board link against CiA 402 drives
            over CANopen (the emulators), pairs side by side, quiet and beside two CPU hogs:
            ISE, and where late SYNCs come from (the SYNC thread waking late, the drives'
            answer slower than a period, incomplete samples)
soak        an hour of simulated lock-step (--soak-seconds): RSS growth of each node after
            warm-up (target <= 5 MB) and the real-time factor at the start and at the end
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import re
import sys
import tempfile
import time

import numpy as np
from scara_model import load_model

SECTIONS = (
    'controller',
    'plant',
    'planner',
    'latency',
    'loop',
    'recorder',
    'loss',
    'live',
    'feedforward',
    'tracking',
    'rt',
    'canopen',
    'soak',
)
DEFAULT_SECTIONS = tuple(s for s in SECTIONS if s != 'soak')  # an hour: only on request


# (what, figure, target) of every section that ran, for --markdown.
ROWS: list[tuple[str, str, str]] = []


def row(what: str, figure: str, target: str = '') -> None:
    ROWS.append((what, figure, target))


def machine() -> str:
    """Return one line naming the machine the figures were measured on."""
    import platform

    cpu = 'unknown CPU'
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    try:
        kb = int(Path('/proc/meminfo').read_text().split()[1])
        memory = f'{kb / 2**20:.0f} GiB'
    except (OSError, ValueError, IndexError):
        memory = '? GiB'
    return (
        f'{cpu}, {os.cpu_count()} cores, {memory}; Linux {platform.release()}; Python '
        f'{platform.python_version()}, numpy {np.__version__}'
    )


def markdown(sections) -> str:
    lines = [
        '# Measured figures',
        '',
        f'Written by `scripts/bench --markdown` on {time.strftime("%Y-%m-%d")}, on '
        f'{machine()}; sections: {", ".join(sections)}.  Medians unless said otherwise; the '
        'machine is shared and noisy, so compare figures measured side by side in one run.',
        '',
        '| what | figure | target |',
        '|---|---|---|',
    ]
    lines += [f'| {w} | {f} | {t} |' for w, f, t in ROWS]
    return '\n'.join(lines) + '\n'


def stats(samples_ns) -> str:
    a = np.asarray(samples_ns, dtype=float) / 1e3
    return f'median {np.median(a):8.2f} us   p99 {np.percentile(a, 99):8.2f} us   (n = {len(a)})'


def timed(fn, args_list) -> np.ndarray:
    out = np.empty(len(args_list))
    clock = time.perf_counter_ns
    for i, args in enumerate(args_list):
        t0 = clock()
        fn(*args)
        out[i] = clock() - t0
    return out


# ---- controller
# -------------------------------------------------------------------------------------


def _inputs(n, seed=1):
    """Realistic sample inputs: transient tracking and steady state (so both tables are used)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        if k % 2:
            theta = tuple(rng.normal(0.0, 0.01, 2))
        else:
            theta = (1e-4, -1e-4)  # constant: steady state, PID mode after 2 samples
        out.append((theta, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0)))
    return out


def _skfuzzy_controller(kb):
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl

    universe = np.linspace(-1, 1, 201)

    def var(cls, name, v):
        x = cls(universe, name)
        for s in v.sets:
            a, b, c = s.centre - s.half_width, s.centre, s.centre + s.half_width
            if s.left_shoulder:
                x[s.label] = fuzz.trapmf(universe, [-2, -2, b, c])
            elif s.right_shoulder:
                x[s.label] = fuzz.trapmf(universe, [a, b, 2, 2])
            else:
                x[s.label] = fuzz.trimf(universe, [a, b, c])
        return x

    E, DE, SE = (var(ctrl.Antecedent, v.name, v) for v in kb.three_input.inputs)
    U = var(ctrl.Consequent, 'U', kb.three_input.output)
    rules = []
    for r in kb.three_input.rules:
        labels = [v.sets[i].label for v, i in zip(kb.three_input.inputs, r.antecedent)]
        rules.append(
            ctrl.Rule(
                E[labels[0]] & DE[labels[1]] & SE[labels[2]],
                U[kb.three_input.output.sets[r.consequent].label],
            )
        )
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))


def _simpful_controller(kb):
    from simpful import FuzzySet, FuzzySystem, LinguisticVariable, Triangular_MF

    fs = FuzzySystem(show_banner=False, verbose=False)
    for v in kb.three_input.inputs:
        sets = []
        for s in v.sets:
            a, b, c = s.centre - s.half_width, s.centre, s.centre + s.half_width
            if s.left_shoulder:
                sets.append(FuzzySet(points=[[-2.0, 1.0], [b, 1.0], [c, 0.0]], term=s.label))
            elif s.right_shoulder:
                sets.append(FuzzySet(points=[[a, 0.0], [b, 1.0], [2.0, 1.0]], term=s.label))
            else:
                sets.append(FuzzySet(function=Triangular_MF(a, b, c), term=s.label))
        fs.add_linguistic_variable(v.name, LinguisticVariable(sets, universe_of_discourse=[-2, 2]))
    for s in kb.three_input.output.sets:
        fs.set_crisp_output_value(s.label, s.centre)
    rules = []
    for r in kb.three_input.rules:
        labels = [v.sets[i].label for v, i in zip(kb.three_input.inputs, r.antecedent)]
        rules.append(
            f'IF (E IS {labels[0]}) AND (DE IS {labels[1]}) AND (SE IS {labels[2]}) '
            f'THEN (U IS {kb.three_input.output.sets[r.consequent].label})'
        )
    fs.add_rules(rules)
    return fs


def _bench_project_laws(model, inputs) -> dict[str, float]:
    """Time one control step of each project law; return the medians [ns]."""
    from vsfuzzy_controller.settings import build_controller

    laws = {
        'vsfuzzy, paper tables (LUT)': build_controller({'controller': 'vsfuzzy'}, model),
        'vsfuzzy, direct inference': build_controller(
            {'controller': 'vsfuzzy', 'surface': 'direct'}, model
        ),
        'fuzzy_pd, paper table': build_controller({'controller': 'fuzzy_pd'}, model),
        'pid': build_controller({'controller': 'pid'}, model),
    }
    results = {}
    for name, law in laws.items():
        law.step(*inputs[0])
        t = timed(law.step, inputs)
        results[name] = np.median(t)
        print(f'  {name:34s} {stats(t)}')
    return results


def _bench_skfuzzy(kb, pts, exact, calls: int) -> float | None:
    """Time the same rules in scikit-fuzzy (median [ns]), None when it is not installed."""
    try:
        sk = _skfuzzy_controller(kb)
    except ImportError:
        print('  scikit-fuzzy not installed (scripts/bench installs requirements/bench.txt)')
        return None

    def sk_step(e):
        out = []
        for j in (0, 1):  # both joints, as the project's step does
            sk.input['E'], sk.input['DE'], sk.input['SE'] = e
            sk.compute()
            out.append(sk.output['U'])
        return out

    n = max(200, calls // 50)
    t = timed(sk_step, [(tuple(p),) for p in pts[np.arange(n) % len(pts)]])
    diff = np.array([sk_step(tuple(p))[0] for p in pts[:200]]) - exact[:200]
    print(f'  {"scikit-fuzzy 0.5 (Mamdani, centroid)":34s} {stats(t)}')
    print(
        f"      agreement with the paper's inference: max |dU| {np.abs(diff).max():.3f}, RMS "
        f'{np.sqrt(np.mean(diff**2)):.3f} (it has min implication and centroid only: no '
        'Larsen product or centre average, so it cannot match)'
    )
    return np.median(t)


def _bench_simpful(kb, pts, exact, calls: int) -> float | None:
    """Time the same rules in simpful (median [ns]), None when it is not installed."""
    try:
        sp = _simpful_controller(kb)
    except ImportError:
        return None

    def sp_step(e):
        out = []
        for j in (0, 1):
            sp.set_variable('E', e[0])
            sp.set_variable('DE', e[1])
            sp.set_variable('SE', e[2])
            out.append(sp.Sugeno_inference(['U'])['U'])
        return out

    n = max(500, calls // 20)
    t = timed(sp_step, [(tuple(p),) for p in pts[np.arange(n) % len(pts)]])
    diff = np.array([sp_step(tuple(p))[0] for p in pts]) - exact
    print(f'  {"simpful 2.12 (Sugeno, singletons)":34s} {stats(t)}')
    print(
        f"      agreement with the paper's inference: max |dU| {np.abs(diff).max():.2e} "
        '(zero-order '
        'Sugeno with min AND = Larsen product + centre average on symmetric sets)'
    )
    return np.median(t)


def _controller_rows(results: dict[str, float]) -> None:
    lut = results['vsfuzzy, paper tables (LUT)']
    row('control step, both joints, LUT `vsfuzzy`', f'{lut / 1e3:.1f} µs', '≤ 10 µs')
    row(
        'direct-inference `vsfuzzy` / `pid`',
        f'{results["vsfuzzy, direct inference"] / 1e3:.1f} µs / {results["pid"] / 1e3:.1f} µs',
    )
    for other in ('scikit-fuzzy', 'simpful'):
        if other in results:
            print(f'  LUT vsfuzzy is {results[other] / lut:,.0f}x faster than {other} (medians)')
            row(
                f'the same rules in {other}',
                f'{results[other] / 1e6:.2f} ms: LUT {results[other] / lut:,.0f}× faster',
                '≥ 1000×' if other == 'scikit-fuzzy' else '≥ 100×',
            )
    print(
        f'  target: LUT vsfuzzy <= 10 us median: {"met" if lut / 1e3 <= 10 else "NOT met"} '
        f'({lut / 1e3:.2f} us)'
    )


def bench_controller(calls: int) -> None:
    """Time a control step of the project's laws, and of the same rules in two fuzzy libraries."""
    from vsfuzzy_inference.fuzzy import load_rule_base

    model = load_model()
    print('\n== controller: one control step for both joints (Python %s)' % sys.version.split()[0])
    results = _bench_project_laws(model, _inputs(calls))
    kb = load_rule_base()
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(-0.45, 0.45, (400, 2)), rng.uniform(-0.95, 0.95, 400)])
    exact = np.array([kb.pid(*p).output for p in pts])
    for name, bench in (('scikit-fuzzy', _bench_skfuzzy), ('simpful', _bench_simpful)):
        median = bench(kb, pts, exact, calls)
        if median is not None:
            results[name] = median
    _controller_rows(results)


# ---- plant
# ------------------------------------------------------------------------------------------


def bench_plant(calls: int) -> None:
    from scara_sim.plant import ScaraPlant, SimConfig

    model = load_model()
    print('\n== plant: one 5 ms sample (RK4 sub-steps, stick-slip)')
    rng = np.random.default_rng(4)
    for sub in (1, 4, 16):
        plant = ScaraPlant(model, model.payload('paper'), SimConfig(sub_steps=sub), (0.3, 1.2))
        torques = [
            (float(30 * math.sin(0.01 * k)) + rng.normal(0, 5), float(2 * math.cos(0.013 * k)))
            for k in range(calls)
        ]
        t = timed(plant.step, [(tq,) for tq in torques])
        if sub == 4:
            row(
                'plant, one 5 ms sample (4 RK4 sub-steps)',
                f'{np.median(t) / 1e3:.1f} µs ({5e6 / np.median(t):.0f}× real time)',
                '≤ 100 µs',
            )
        print(
            f'  sub_steps {sub:3d} ({"default" if sub == 4 else "       "})  {stats(t)}   '
            f'{5e6 / np.median(t):6.0f}x real time'
        )


# ---- planner
# ----------------------------------------------------------------------------------------


def bench_planner(seconds: float = 10.0) -> None:
    from path_planner.settings import plan_from_parameters

    model = load_model()
    print('\n== planner')
    t = []
    for _ in range(30):
        t0 = time.perf_counter_ns()
        ref = plan_from_parameters({'path': 'hexagon', 'v_max': 0.4}, model)
        t.append(time.perf_counter_ns() - t0)
    row('plan + validate the 400 mm/s hexagon', f'{np.median(t) / 1e6:.1f} ms', '≤ 50 ms')
    print(
        f'  plan + validate the hexagon at 400 mm/s ({ref.samples} samples): '
        f'median {np.median(t) / 1e6:.2f} ms, max {np.max(t) / 1e6:.2f} ms (target <= 50 ms)'
    )
    from vsfuzzy_ros.processes import NodeGroup, NodeSpec

    spec = NodeSpec(
        'planner',
        'path_planner',
        'planner',
        {'timing': 'realtime', 'path': 'hexagon', 'v_max': 0.4, 'repeat': 50},
    )
    with NodeGroup([spec], domain_id=_domain()) as group:
        time.sleep(2.0)  # started and streaming
        pid = group['planner'].proc.pid
        c0, w0 = _cpu_seconds(pid), time.monotonic()
        time.sleep(seconds)
        c1, w1 = _cpu_seconds(pid), time.monotonic()
    share = (c1 - c0) / (w1 - w0)
    row('planner node streaming at 200 Hz', f'{share:.0%} of a core', '< 5 %')
    print(
        f'  planner node streaming at 200 Hz (real time, no subscriber): {share:.1%} of one core '
        f'over {seconds:.0f} s, whole process incl. DDS threads (target < 5 %)'
    )


def _cpu_seconds(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _domain() -> int:
    from vsfuzzy_ros.testing import fresh_domain_ids

    os.environ.setdefault('VSFUZZY_TEST_DOMAIN_BASE', str(30 + os.getpid() % 40))
    return next(fresh_domain_ids())


# ---- latency
# ----------------------------------------------------------------------------------------


def bench_latency(samples: int) -> None:
    import rclpy
    from sensor_msgs.msg import JointState
    from vsfuzzy_ros import qos
    from vsfuzzy_ros.joint_state import make_joint_state
    from vsfuzzy_ros.node import make_executor
    from vsfuzzy_ros.processes import NodeGroup, NodeSpec

    model = load_model()
    names = model.joint_names
    print(
        '\n== latency: joint_states -> joint_commands through the controller node (another '
        'process), '
        f'{samples} samples'
    )
    for executor in ('events', 'single'):
        os.environ['VSFUZZY_EXECUTOR'] = executor
        domain = _domain()
        with NodeGroup(
            [NodeSpec('controller', 'vsfuzzy_controller', 'controller', {})], domain_id=domain
        ):
            rclpy.init(domain_id=domain)
            node = rclpy.create_node('latency_driver')
            got = []
            node.create_subscription(
                JointState,
                'joint_commands',
                lambda m: got.append(time.perf_counter_ns()),
                qos.CONTROL,
            )
            pub_s = node.create_publisher(JointState, 'joint_states', qos.STREAM)
            pub_r = node.create_publisher(JointState, 'joint_reference', qos.STREAM)
            ex = make_executor('events')
            ex.add_node(node)
            deadline = time.monotonic() + 30
            while (
                pub_s.get_subscription_count() == 0 or node.count_publishers('joint_commands') == 0
            ) and time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.05)
            time.sleep(0.5)
            rtt = []
            rng = np.random.default_rng(5)
            for k in range(samples + 200):
                stamp = k * 5_000_000
                pos = tuple(rng.normal(0, 0.01, 2))
                pub_r.publish(make_joint_state(names, stamp, (0.0, 0.0), (0.0, 0.0)))
                n0 = len(got)
                t0 = time.perf_counter_ns()
                pub_s.publish(make_joint_state(names, stamp, pos, (0.0, 0.0)))
                while len(got) == n0:
                    ex.spin_once(timeout_sec=1.0)
                if k >= 200:  # warm-up excluded
                    rtt.append(got[-1] - t0)
            node.destroy_node()
            rclpy.shutdown()
        label = 'EventsExecutor' if executor == 'events' else 'SingleThreadedExecutor'
        print(f'  controller on the {label:22s} round trip {stats(rtt)}')
        if executor == 'events':
            a = np.asarray(rtt, dtype=float) / 1e6
            row(
                'joint_states → joint_commands round trip through the controller node',
                f'{np.median(a):.2f} ms (p99 {np.percentile(a, 99):.2f} ms)',
                '≤ 1 ms p99',
            )
    os.environ.pop('VSFUZZY_EXECUTOR', None)
    print(
        "  (a round trip is two DDS hops plus the controller: an upper bound on the node's own "
        'latency; target <= 1 ms p99)'
    )


# ---- closed loop
# -------------------------------------------------------------------------------------


def bench_loop(seconds: float) -> None:
    from vsfuzzy_ros.processes import NodeGroup, NodeSpec

    print(
        f'\n== closed loop over DDS in lock-step: sim + controller + planner, {seconds:.0f} s '
        'simulated'
    )
    for executor in ('events', 'single'):
        os.environ['VSFUZZY_EXECUTOR'] = executor
        specs = [
            NodeSpec('controller', 'vsfuzzy_controller', 'controller', {}),
            NodeSpec('planner', 'path_planner', 'planner', {'path': 'square', 'repeat': 10}),
            NodeSpec('sim', 'scara_sim', 'sim', {'duration': seconds}),
        ]
        with (
            tempfile.TemporaryDirectory() as logs,
            NodeGroup(specs, domain_id=_domain(), log_dir=Path(logs)) as g,
        ):
            g.wait_for('sim', 60 + seconds * 2)
            log = g['sim'].log()
        rtf = float(
            re.findall(
                rf'simulated {seconds:.3f} s; \d+ samples, real-time factor ([0-9.]+)', log
            )[-1]
        )
        label = 'EventsExecutor' if executor == 'events' else 'SingleThreadedExecutor'
        row(
            f'closed loop sim + controller + planner over DDS, lock-step ({label})',
            f'{rtf:.1f}× real time ({5.0 / rtf:.2f} ms per sample)',
            '≥ 5× (stretch 10×)' if executor == 'events' else '',
        )
        print(
            f'  {label:22s} real-time factor {rtf:5.2f}   per-sample round trip {5.0 / rtf:.3f} '
            'ms '
            '(sim publishes sample k -> planner and controller answer -> sim integrates 5 ms)'
        )
    os.environ.pop('VSFUZZY_EXECUTOR', None)
    print('  targets: >= 5x real time, stretch 10x')


# ---- recorder throughput
# ----------------------------------------------------------------------------


def _flood_once(rate: float, seconds: float, compression: str = 'none') -> tuple[int, int, int]:
    """(sent, received, lost) of one flood into a fresh recorder writing ``compression`` chunks."""
    import json
    import signal
    import subprocess

    from vsfuzzy_ros.processes import NodeGroup, NodeSpec
    import yaml

    topics = [f'/flood/t{i}' for i in range(5)]
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / 'bag'
        args = ('-o', str(bag), '--compression', compression, *topics)
        spec = NodeSpec('recorder', 'vsfuzzy_experiments', 'record', {}, args)
        with NodeGroup([spec], domain_id=_domain(), log_dir=Path(tmp) / 'logs') as group:
            out = subprocess.run(
                [
                    sys.executable,
                    '-m',
                    'vsfuzzy_bag.flood',
                    '--rate',
                    str(rate),
                    '--seconds',
                    str(seconds),
                ],
                env=group.env,
                capture_output=True,
                text=True,
                timeout=300,
            ).stdout
            time.sleep(1.5)
            os.killpg(group['recorder'].proc.pid, signal.SIGINT)
            group['recorder'].wait(timeout=120)
        info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        lost = sum(json.loads(info['custom_data']['vsfuzzy.lost_messages']).values())
        received = sum(t['message_count'] for t in info['topics_with_message_count'])
    return int(out.splitlines()[-1].split()[1]), received, lost  # 'sent N in ...'


def _writer_rate(kind: str, messages: int = 100_000) -> float:
    """
    Messages/s through a bag writer alone, in this process: JointState CDR of 2 joints.

    ``kind``: 'rosbags' (rosbags' own MCAP writer: no CRCs, uncompressed, the recorder's writer
    before chunk CRCs) or one of the recorder's compressions (McapStorage, with every CRC).
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    from vsfuzzy_bag.bagio import BagWriter, project_typestore

    store = project_typestore()
    msg = store.types['sensor_msgs/msg/JointState'](
        header=store.types['std_msgs/msg/Header'](
            stamp=store.types['builtin_interfaces/msg/Time'](sec=1, nanosec=2), frame_id=''
        ),
        name=['base', 'elbow'],
        position=np.array([0.1, 0.2]),
        velocity=np.array([0.3, 0.4]),
        effort=np.array([0.5, 0.6]),
    )
    data = bytes(store.serialize_cdr(msg, 'sensor_msgs/msg/JointState'))
    with tempfile.TemporaryDirectory() as tmp:
        if kind == 'rosbags':
            writer = Writer(Path(tmp) / 'bag', version=9, storage_plugin=StoragePlugin.MCAP)
            writer.open()
            conn = writer.add_connection('/j', 'sensor_msgs/msg/JointState', typestore=store)
            t0 = time.perf_counter()
            for k in range(messages):
                writer.write(conn, 1_000_000 * k, data)
            writer.close()
        else:
            bag = BagWriter(Path(tmp) / 'bag', compression=kind, typestore=store)
            bag.add_topic('/j', 'sensor_msgs/msg/JointState')
            t0 = time.perf_counter()
            for k in range(messages):
                bag.write('/j', 1_000_000 * k, data)
            bag.close()
        return messages / (time.perf_counter() - t0)


RECORDER_WRITERS = ('rosbags', 'none', 'lz4', 'zstd')


def bench_recorder(trials: int = 3, seconds: float = 4.0) -> None:
    print(
        '\n== recorder: the bag writer alone (100k JointState messages, in this process), '
        f'{trials + 2} rounds, the writers interleaved in each; rosbags = the writer before chunk '
        "CRCs (no CRC, uncompressed), none / lz4 / zstd = the recorder's with every CRC"
    )
    rates = {k: [] for k in RECORDER_WRITERS}
    for _ in range(trials + 2):
        for kind in RECORDER_WRITERS:
            rates[kind].append(_writer_rate(kind))
    base = float(np.median(rates['rosbags']))
    for kind in RECORDER_WRITERS:
        med = float(np.median(rates[kind]))
        row(f'bag writer alone, {kind}', f'{med:,.0f} msg/s ({med / base * 100:.0f} % of rosbags)')
        print(f'  {kind:8s} {med:10,.0f} msg/s (median; {med / base * 100:5.1f} % of rosbags)')
    print(
        '\n== recorder: JointState on 5 topics (qos.STREAM: reliable, depth 1000), '
        f'{seconds:.0f} s per trial, {trials} trials per rate and compression, the compressions '
        'interleaved; the publisher runs on the other core'
    )
    for rate in (12_500, 25_000, 35_000, 45_000):
        results = {c: [] for c in RECORDER_WRITERS[1:]}
        for _ in range(trials):
            for compression in results:
                results[compression].append(_flood_once(rate, seconds, compression))
        for compression, runs in results.items():
            shares = [lost / sent * 100 for sent, _, lost in runs]
            exact = all(received + lost == sent for sent, received, lost in runs)
            row(
                f'recorder ({compression}), JointState on 5 topics at {rate:,} msg/s',
                f'lost {float(np.median(shares)):.2f} % (median of {trials}); received + '
                f'counted = sent: {exact}',
                '25k msg/s without loss' if rate == 25_000 else '',
            )
            print(
                f'  {rate:7d} msg/s offered, {compression:4s}: lost '
                + ', '.join(f'{x:5.2f} %' for x in shares)
                + f'  (median {float(np.median(shares)):5.2f} %); received + counted lost == '
                f'sent: {exact}'
            )
    print(
        '  target: 25k msg/s over 5 topics without loss (the fault campaign measured loss from '
        '12.5k, silently); beyond what one core records, every lost message is counted'
    )


# ---- two hosts with packet loss
# -----------------------------------------------------------------------


def bench_loss(trials: int = 3) -> None:
    from vsfuzzy_analysis.metrics import compute_metrics
    from vsfuzzy_bringup.netns import namespaces_available, TwoHosts
    from vsfuzzy_bringup.runner import run_over_dds
    from vsfuzzy_scenarios.in_process import run_in_process
    from vsfuzzy_scenarios.scenario import Scenario

    print(
        f'\n== lock-step square across two network namespaces (veth), {trials} runs each, side '
        'by side'
    )
    why = namespaces_available(loss=True)
    if why:
        print(f'  not run: {why}')
        return
    model = load_model()
    scenario = Scenario.load('square_200')
    expected = compute_metrics(run_in_process(scenario, model), model).ise_mm2s
    rtf = {0.0: [], 2.0: []}
    identical = True
    for _ in range(trials):
        for loss in rtf:
            with (
                tempfile.TemporaryDirectory() as tmp,
                TwoHosts(loss_percent=loss, tag=f'b{int(loss)}') as h,
            ):
                pre = {
                    'sim': h.a.prefix,
                    'recorder': h.a.prefix,
                    'planner': h.b.prefix,
                    'controller': h.b.prefix,
                }
                run = run_over_dds(
                    scenario,
                    model,
                    Path(tmp) / 'bag',
                    domain_id=_domain(),
                    discovery='subnet',
                    prefixes=pre,
                    timeout=300,
                )
            rtf[loss].append(run.real_time_factor)
            identical &= compute_metrics(run, model).ise_mm2s == expected
    med = {k: float(np.median(v)) for k, v in rtf.items()}
    print(
        f'  loss-free: real-time factor {", ".join(f"{x:.2f}" for x in rtf[0.0])} (median '
        f'{med[0.0]:.2f})'
    )
    print(
        f'  2 % loss : real-time factor {", ".join(f"{x:.2f}" for x in rtf[2.0])} (median '
        f'{med[2.0]:.2f}), '
        f'{med[2.0] / med[0.0] * 100:.0f} % of loss-free'
    )
    row(
        'lock-step square across two network namespaces',
        f'real-time factor {med[0.0]:.2f} loss-free, {med[2.0]:.2f} with 2 % loss '
        f'({med[2.0] / med[0.0]:.0%}); ISE identical: {identical}',
        '≥ 50 % with 2 % loss',
    )
    print(
        f'  ISE bit-identical to the in-process run in every run: {identical} ({expected!r} mm^2 '
        's)'
    )
    print('  target: >= 50 % of the loss-free real-time factor, ISE identical')


# ---- feedforward
# ------------------------------------------------------------------------------------


def bench_feedforward() -> None:
    from vsfuzzy_analysis.metrics import compute_metrics
    from vsfuzzy_scenarios.in_process import run_in_process
    from vsfuzzy_scenarios.scenario import Scenario, ScenarioError, tuned_params_file

    model = load_model()
    print(
        "\n== feedforward: each law tuned without feedforward, the same with the model's inverse "
        'dynamics added (mid-sample, Coulomb band 0.05 rad/s), and tuned with it '
        '(LAW-feedforward), in-process: true ISE beside the exact floor of the reading'
    )
    # (scenario, payload in the arm, payload the model assumes)
    cases = [('square_200', None, 'none'), ('square_400', None, 'none')]
    cases += [('hexagon_400', None, 'none'), ('hexagon_400', 'paper', 'paper')]
    cases.append(('hexagon_400', 'paper', 'none'))  # a payload the model does not know
    for law in ('fuzzy_pd', 'vsfuzzy', 'vsfuzzy_soft', 'pid'):
        for name, payload, assumed in cases:
            base = Scenario.load(name)
            if payload:
                base = base.with_overrides(payload=payload, name=name)
            ise, floor = [], math.nan
            for tuned, ff in ((law, False), (law, True), (f'{law}-feedforward', True)):
                try:
                    s = base.with_controller_params(tuned_params_file(tuned))
                except ScenarioError:
                    ise.append(math.nan)
                    continue
                if ff:
                    s.controller.update(
                        {'feedforward.mode': 'model', 'feedforward.payload': assumed}
                    )
                m = compute_metrics(run_in_process(s, model), model)
                ise.append(m.ise_true_mm2s)
                floor = m.floor_mm2s
            where = name
            if payload:
                where += ' 3.76 kg' + (', not in the model' if assumed == 'none' else '')
            print(
                f'  {law:12s} {where:37s} ISE {ise[0]:10.4f} -> {ise[1]:8.4f} with feedforward, '
                f'{ise[2]:8.4f} tuned with it ({ise[2] / floor:4.1f}x the floor {floor:.5f})'
            )
            row(
                f'feedforward, `{law}`, {where}',
                f'ISE {ise[0]:.4g} → {ise[1]:.4f} (feedforward added) → {ise[2]:.4f} mm²·s '
                f'(tuned with it: {ise[2] / floor:.1f}× the exact floor {floor:.5f})',
            )


# ---- tracking
# ---------------------------------------------------------------------------------------


def bench_tracking() -> None:
    """Print true and measured ISE beside the exact floor, model right and wrong, per option."""
    from .tracking import print_rows, tracking_rows

    model = load_model()
    print(
        '\n== tracking: each shipped tuned law with feedforward (LAW-feedforward), in-process, '
        'on the training paths (square 200, hexagon 400) and held-out ones (triangle 400, '
        'octagon 400), the model right and wrong (payload not in it, friction x1.3 / x0.7): '
        'true and measured ISE [mm^2 s] beside the exact floor of the reading; each controller '
        'option on and off'
    )
    t0 = time.monotonic()
    rows, skipped = tracking_rows(model)
    print_rows(rows, skipped)
    print(f'  {len(rows)} runs in {time.monotonic() - t0:.0f} s')
    cases: dict[tuple[str, str], list] = {}
    for r in rows:
        if r.option == 'as shipped' and not r.error:
            cases.setdefault((r.path, r.plant), []).append(r)
    for (path, plant), shipped in cases.items():
        laps = f', {shipped[0].laps} laps' if shipped[0].laps > 1 else ''
        row(
            f'tracking, {path}, {plant}{laps}: true ISE [mm²·s] (× the exact floor '
            f'{shipped[0].floor:.4g}) of each LAW-feedforward',
            ', '.join(f'`{r.law}` {r.ise_true:.4g} ({r.ratio:.1f}×)' for r in shipped),
        )


# ---- real-time loop
# ---------------------------------------------------------------------------------


def bench_rt(seconds: float = 20.0) -> None:
    """Measure a 5 ms loop's lateness, plain and with the real-time settings, quiet and loaded."""
    import json
    import subprocess

    print(
        f'\n== rt: a 5 ms loop of absolute deadlines (about 0.7 ms of Python work a cycle) for '
        f'{seconds:.0f} s, plain and with realtime.priority 80, lock_memory, freeze_gc; quiet and '
        'beside two CPU hogs'
    )
    probe = 'from vsfuzzy_params.realtime import probe_main; raise SystemExit(probe_main())'
    results = {}
    for load in ('quiet', 'two CPU hogs'):
        hogs = []
        if load != 'quiet':
            hogs = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(2)]
        try:
            for mode in ('plain', 'rt'):
                out = subprocess.run(
                    [sys.executable, '-c', probe, str(seconds), mode],
                    capture_output=True,
                    text=True,
                    timeout=seconds * 3 + 30,
                )
                data = json.loads(out.stdout or '{}')
                if 'error' in data or 'lateness' not in data:
                    print(f'  {load:13s} {mode:5s} not measured: {data.get("error", out.stderr)}')
                    continue
                late = np.asarray(data['lateness']) * 1e3
                figures = [np.median(late), *np.percentile(late, [99, 99.9]), late.max()]
                results[(load, mode)] = figures
                print(
                    f'  {load:13s} {mode:5s} lateness p50 {figures[0]:6.3f}  p99 {figures[1]:7.3f}'
                    f'  p99.9 {figures[2]:7.3f}  max {figures[3]:7.3f} ms, involuntary context '
                    f'switches {data["involuntary_switches"]}'
                )
                row(
                    f'5 ms loop, '
                    f'{"real-time settings" if mode == "rt" else "default scheduling"}, {load}',
                    f'lateness p50 {figures[0]:.3f} / p99 {figures[1]:.3f} / p99.9 '
                    f'{figures[2]:.3f} / max {figures[3]:.2f} ms',
                    'p99 ≤ 0.2 ms (real-time, two hogs)' if mode == 'rt' and hogs else '',
                )
        finally:
            for h in hogs:
                h.kill()
                h.wait()
    loaded = results.get(('two CPU hogs', 'rt')), results.get(('two CPU hogs', 'plain'))
    if all(loaded):
        print(
            f'  under two hogs: p99 {loaded[0][1]:.3f} ms with the settings against '
            f'{loaded[1][1]:.3f} ms without (target: <= 0.2 ms against >= 5 ms)'
        )


# ---- CANopen against the board link ----------------------------------------------------------
def _hardware_pair(model, folder: Path) -> list[tuple[str, float, dict]]:
    import socket

    from vsfuzzy_ros.testing import fresh_domain_ids

    from scara_cia402.bus import UDP_MULTICAST_GROUP
    from vsfuzzy_analysis.metrics import compute_metrics
    from vsfuzzy_bringup.hardware import run_on_hardware
    from vsfuzzy_scenarios.scenario import Scenario

    out = []
    for backend in ('link', 'canopen'):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(('127.0.0.1', 0))
            port = s.getsockname()[1]
        try:
            run, diag = run_on_hardware(
                Scenario.load('square_200'),
                model,
                folder / f'{backend}{len(list(folder.iterdir()))}',
                domain_id=next(fresh_domain_ids()),
                board=('127.0.0.1', port),
                can=('udp_multicast', UDP_MULTICAST_GROUP) if backend == 'canopen' else None,
            )
        except RuntimeError as exc:  # a fault stopped the run: reported, not a figure
            out.append((backend, math.nan, {'faults': str(exc)}))
            continue
        run.theta_true = None  # the board reports counters only: measured against measured
        out.append((backend, compute_metrics(run, model).ise_mm2s, diag))
    return out


def bench_canopen(pairs: int = 3) -> None:
    """Run the square through the bridge: the link and CANopen side by side, quiet and loaded."""
    import subprocess

    model = load_model()
    print(
        f'\n== canopen: square_200 through the hardware bridge (board-synchronous), {pairs} pairs '
        'board link / CiA 402 over CANopen (udp_multicast), quiet and beside two CPU hogs'
    )
    for load in ('quiet', 'two CPU hogs'):
        hogs = []
        if load != 'quiet':
            hogs = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(2)]
        ise = {'link': [], 'canopen': []}
        try:
            with tempfile.TemporaryDirectory() as tmp:
                for _ in range(pairs):
                    for backend, value, diag in _hardware_pair(model, Path(tmp)):
                        ise[backend].append(value)
                        if backend == 'canopen':
                            print(
                                f'  {load:13s} canopen ISE {value:7.2f}  SYNCs '
                                f'{diag.get("can_syncs")}, late {diag.get("late_cycles")} '
                                f'(late wake-ups {diag.get("late_wakeups")}, answers slower '
                                f'than 5 ms {diag.get("slow_answers")}, max answer '
                                f'{diag.get("max_answer_ms")} ms), incomplete '
                                f'{diag.get("can_incomplete_samples")}, faults '
                                f'{diag.get("faults") or "none"}'
                            )
                        else:
                            print(
                                f'  {load:13s} link    ISE {value:7.2f}'
                                + (f'  ({diag["faults"]})' if math.isnan(value) else '')
                            )
        finally:
            for h in hogs:
                h.kill()
                h.wait()
        link, can = np.nanmedian(ise['link']), np.nanmedian(ise['canopen'])
        ratio = can / link
        print(f'  {load}: median ISE link {link:.2f}, CANopen {can:.2f} mm^2 s ({ratio:.2f}x)')
        row(
            f'square 200 through the bridge, {load}',
            f'ISE median link {link:.2f} / CANopen {can:.2f} mm²·s ({can / link:.2f}×)',
            'CANopen within 15 % of the link',
        )


# ---- soak
# -------------------------------------------------------------------------------------------


def _rss_mb(pid: int) -> float:
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024.0
    return math.nan


def bench_live(trials: int = 5) -> None:
    """Measure the live view's cost on the lock-step square, with a Foxglove client."""
    import shutil
    import socket
    import subprocess

    from vsfuzzy_analysis.metrics import compute_metrics
    from vsfuzzy_bringup.runner import run_over_dds
    from vsfuzzy_scenarios.scenario import Scenario

    print(
        '\n== live: the lock-step square without / with the live view and a Foxglove client '
        f'(@foxglove/ws-protocol), {trials} back-to-back pairs'
    )
    root = Path(os.environ.get('VSFUZZY_ROOT', '.'))  # set by scripts/bench
    js = root / 'src/vsfuzzy_experiments/test/js/live_client.mjs'
    node = shutil.which('node')
    model, scenario = load_model(), Scenario.load('square_200')
    rtf: dict[str, list[float]] = {'without': [], 'with': []}
    ise = set()
    with tempfile.TemporaryDirectory() as tmp:

        def one(k: int, live: bool) -> None:
            port, client = None, None
            if live:
                with socket.socket() as s:
                    s.bind(('127.0.0.1', 0))
                    port = s.getsockname()[1]
                if node and js.exists():
                    command = [node, str(js), f'ws://127.0.0.1:{port}', '120']
                    client = subprocess.Popen(command, stdout=subprocess.DEVNULL)
            try:
                run = run_over_dds(
                    scenario,
                    model,
                    Path(tmp) / f'{"l" if live else "b"}{k}',
                    domain_id=_domain(),
                    live=('127.0.0.1', port) if live else None,
                    live_wait=60.0 if client is not None else 0.0,  # watched from sample 0
                )
            finally:
                if client is not None:
                    client.wait(timeout=60)
            rtf['with' if live else 'without'].append(run.real_time_factor)
            ise.add(compute_metrics(run, model).ise_mm2s)

        for k in range(trials):  # pairs back to back, in alternating order
            for live in (k % 2 == 1, k % 2 == 0):
                one(k, live)
    a, b = float(np.median(rtf['without'])), float(np.median(rtf['with']))
    pairs = float(np.median([w / o for o, w in zip(rtf['without'], rtf['with'])]))
    print(
        f'  real-time factor without the live view: median {a:.2f} {np.round(rtf["without"], 2)}'
    )
    print(f'  real-time factor with it and a client:  median {b:.2f} {np.round(rtf["with"], 2)}')
    row(
        'live view with a Foxglove client, lock-step square',
        f'real-time factor {b:.2f} with, {a:.2f} without (pairs: {pairs:.0%})',
        '≥ 80 %',
    )
    print(
        f'  ratio of the medians {b / a:.0%}, median of the back-to-back pairs {pairs:.0%} '
        f'(target >= 80 %); ISE identical in every run: {len(ise) == 1}'
    )
    if not node:
        print('  (no Node.js: the live view ran without a client)')


def bench_soak(seconds: float) -> None:
    from vsfuzzy_ros.processes import NodeGroup, NodeSpec

    from vsfuzzy_bringup.runner import recorder_spec

    print(
        f'\n== soak: {seconds:.0f} s of simulated lock-step (sim + controller + planner + '
        'recorder, the '
        'square repeated), RSS sampled every 10 s of wall time'
    )
    repeat = int(seconds / 5.3) + 2
    with tempfile.TemporaryDirectory() as tmp:
        specs = [
            recorder_spec(Path(tmp) / 'bag', sim_time=True, compress=True),
            NodeSpec('controller', 'vsfuzzy_controller', 'controller', {}),
            NodeSpec('planner', 'path_planner', 'planner', {'path': 'square', 'repeat': repeat}),
            NodeSpec(
                'sim',
                'scara_sim',
                'sim',
                {
                    'duration': seconds,
                    'progress_interval': 10.0,
                    'min_state_subscribers': 2,
                    'min_clock_subscribers': 2,
                    'start_delay': 0.5,
                },
            ),
        ]
        samples: dict[str, list[tuple[float, float]]] = {s.name: [] for s in specs}
        with NodeGroup(specs, domain_id=_domain(), log_dir=Path(tmp) / 'logs') as g:
            t0 = time.monotonic()
            while g['sim'].returncode is None and time.monotonic() - t0 < seconds + 600:
                for name, proc in g.procs.items():
                    if proc.returncode is None:
                        samples[name].append((time.monotonic() - t0, _rss_mb(proc.proc.pid)))
                time.sleep(10.0)
            log = g['sim'].log()
        progress = [
            (float(w), float(t))
            for w, t in re.findall(r'\[(\d+\.\d+)\] \[sim\]: simulated ([0-9.]+) s;', log)
        ]
    for name, series in samples.items():
        if len(series) < 4:
            print(f'  {name:10s} too few samples')
            continue
        warm = series[len(series) // 10 or 1]
        print(
            f'  {name:10s} RSS after warm-up {warm[1]:7.1f} MB, at the end {series[-1][1]:7.1f} '
            'MB: growth '
            f'{series[-1][1] - warm[1]:+6.1f} MB over {series[-1][0] - warm[0]:.0f} s wall'
        )
    if len(progress) >= 3:
        # (wall, simulated) of the sim's progress lines: the rate of the first and of the last
        # stretch.
        def rate(a, b):
            return (b[1] - a[1]) / (b[0] - a[0])

        print(
            f'  real-time factor: {rate(progress[0], progress[1]):.2f} at the start, '
            f'{rate(progress[-2], progress[-1]):.2f} at the end ({progress[-1][1]:.0f} s '
            'simulated)'
        )
    print('  target: RSS growth <= 5 MB per node after warm-up')


def main(args=None, extra: dict | None = None, doc: str = '') -> int:
    """
    Run the benchmarks; ``extra``: the sections of a package above this one (name: function).

    They run after this package's own (before the soak); ``doc`` describes them in the help.
    """
    extra = extra or {}
    parser = argparse.ArgumentParser(
        prog='bench',
        description=__doc__.split('\n\n')[0],
        epilog='\n\n'.join(__doc__.split('\n\n')[1:]) + doc,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument('--only', choices=SECTIONS + tuple(extra), action='append')
    parser.add_argument('--calls', type=int, default=20000, help='calls per timed step (>= 10000)')
    parser.add_argument(
        '--soak-seconds', type=float, default=3600.0, help='simulated time of the soak [s]'
    )
    parser.add_argument(
        '--markdown',
        type=Path,
        metavar='FILE',
        help='also write the figures as a Markdown table, naming the machine (docs/figures.md)',
    )
    options = parser.parse_args(sys.argv[1:] if args is None else args)
    sections = options.only or DEFAULT_SECTIONS + tuple(extra)
    print(f'vsfuzzy benchmarks on {os.cpu_count()} cores, {time.strftime("%Y-%m-%d %H:%M")}')
    if 'controller' in sections:
        bench_controller(options.calls)
    if 'plant' in sections:
        bench_plant(options.calls)
    if 'planner' in sections:
        bench_planner()
    if 'latency' in sections:
        bench_latency(10000)
    if 'loop' in sections:
        bench_loop(20.0)
    if 'recorder' in sections:
        bench_recorder()
    if 'loss' in sections:
        bench_loss()
    if 'live' in sections:
        bench_live()
    if 'feedforward' in sections:
        bench_feedforward()
    if 'tracking' in sections:
        bench_tracking()
    if 'rt' in sections:
        bench_rt()
    if 'canopen' in sections:
        bench_canopen()
    for name, function in extra.items():
        if name in sections:
            function()
    if 'soak' in sections:
        bench_soak(options.soak_seconds)
    if options.markdown:
        options.markdown.write_text(markdown(sections))
        print(f'\nwrote {options.markdown}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
