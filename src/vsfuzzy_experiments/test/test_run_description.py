"""
A bag tells its laps, the controller's view and the model estimates; the tracking bench's rows.

The bag is written here from an in-process run, topic by topic as the graph publishes them (no
DDS): the loader must find in it what the in-process run knows.
"""

import json

import numpy as np
import pytest
from scara_model import load_model
from vsfuzzy_analysis.metrics import compute_metrics
from vsfuzzy_analysis.runs import load_bag
from vsfuzzy_bag.bagio import BagWriter, project_typestore
from vsfuzzy_bag.bagio import RUN_DESCRIPTION_KEY
from vsfuzzy_scenarios.in_process import run_in_process
from vsfuzzy_scenarios.scenario import Scenario

MODEL = load_model()
T0 = 1_000_000_000  # ns, the first sample's stamp
STORE = project_typestore()


def _store_message(msg, typename: str):
    """Return an rclpy message as the bag's type store's (rosbags serialises it)."""
    fields = {}
    for name, ftype in msg.get_fields_and_field_types().items():
        value = getattr(msg, name)
        if ftype.startswith('sequence<'):
            inner = ftype[len('sequence<') : -1]  # noqa: E203
            if '/' in inner:
                value = [_store_message(v, _full(inner)) for v in value]
            elif inner == 'string':
                value = list(value)
            else:
                value = np.asarray(value, dtype=np.float64 if inner == 'double' else None)
        elif '/' in ftype:
            value = _store_message(value, _full(ftype))
        fields[name] = value
    return STORE.types[typename](**fields)


def _full(ftype: str) -> str:
    pkg, name = ftype.split('/')
    return f'{pkg}/msg/{name}'


def _cdr(msg, typename: str) -> bytes:
    return bytes(STORE.serialize_cdr(_store_message(msg, typename), typename))


def _messages(run, k: int):
    """Yield (topic, type, message) of sample k as the graph publishes them."""
    from geometry_msgs.msg import PointStamped
    from vsfuzzy_msgs.msg import ControllerState, JointControlState, ModelEstimates
    from vsfuzzy_ros.joint_state import make_joint_state, ns_to_stamp

    names, stamp = MODEL.joint_names, T0 + k * 5_000_000
    js = 'sensor_msgs/msg/JointState'
    yield '/joint_states', js, make_joint_state(names, stamp, run.theta_meas[k], (0.0, 0.0))
    yield '/sim/true_joint_states', js, make_joint_state(names, stamp, run.theta_true[k])
    ref = make_joint_state(names, stamp, run.theta_ref[k], run.omega_ref[k])
    yield '/joint_reference', js, ref
    xy = PointStamped()
    xy.header.stamp = ns_to_stamp(stamp)
    xy.point.x, xy.point.y = (float(v) for v in run.xy_ref[k])
    yield '/cartesian_reference', 'geometry_msgs/msg/PointStamped', xy
    state = ControllerState(controller=run.controller)
    state.header.stamp = ns_to_stamp(stamp)
    state.joints = [
        JointControlState(
            name=names[j],
            measured_position=float(run.theta_ctrl[k, j]),
            torque=float(run.torque[k, j]),
        )
        for j in (0, 1)
    ]
    yield '/controller_state', 'vsfuzzy_msgs/msg/ControllerState', state
    if k % 10 == 0:  # estimates every 10th sample: their own stamps
        est = ModelEstimates(mode='payload', name=['payload_mass', 'payload_inertia'])
        est.header.stamp = ns_to_stamp(stamp)
        est.value = [3.76 * k / run.samples, 0.0]
        est.nominal = [0.0, 0.0]
        yield '/model_estimates', 'vsfuzzy_msgs/msg/ModelEstimates', est


def _write_bag(run, scenario, path):
    bag = BagWriter(path)
    for k in range(run.samples):
        for topic, msgtype, msg in _messages(run, k):
            bag.add_topic(topic, msgtype)
            bag.write(topic, T0 + k * 5_000_000, _cdr(msg, msgtype))
    bag.set_custom_data(RUN_DESCRIPTION_KEY, scenario.description_json(plant='sim'))
    bag.close()


@pytest.fixture(scope='module')
def two_laps():
    s = Scenario.load('hexagon_400')
    s.planner['repeat'] = 2
    s.sim.update({'payload_mass': 3.76, 'payload_inertia': 0.012})
    return s, run_in_process(s, MODEL)


def test_a_bag_gives_the_laps_the_controllers_view_the_estimates_and_the_truth(two_laps, tmp_path):
    scenario, run = two_laps
    assert len(run.laps) == 2 and 0.35 < run.laps[1] / run.samples < 0.5  # lap 2 has the hold
    _write_bag(run, scenario, tmp_path / 'bag')
    bag = load_bag(tmp_path / 'bag')
    assert json.loads(scenario.description_json(plant='sim'))['planner']['repeat'] == 2
    assert list(bag.laps) == list(run.laps)
    assert np.array_equal(bag.theta_ctrl, run.theta_ctrl)
    assert bag.truth == run.truth and bag.truth['payload_mass'] == 3.76
    assert bag.truth['coulomb_2'] == MODEL.coulomb_friction[1]
    assert list(bag.estimates) == ['payload_mass', 'payload_inertia']
    assert len(bag.estimates_t) == len(range(0, run.samples, 10))
    assert bag.estimates_t[1] == pytest.approx(0.05)
    assert bag.estimates_nominal == {'payload_mass': 0.0, 'payload_inertia': 0.0}
    a, b = compute_metrics(run, MODEL), compute_metrics(bag, MODEL)
    assert [lap.ise_true_mm2s for lap in b.laps] == [lap.ise_true_mm2s for lap in a.laps]
    assert b.ise_measured_mm2s == a.ise_measured_mm2s and b.floor_mm2s == a.floor_mm2s
    # The estimate at the end of lap 1: the last one published at or before it.
    k = (int(run.laps[1]) - 1) // 10 * 10
    assert b.laps[0].estimates['payload_mass'] == pytest.approx(3.76 * k / run.samples)


def test_a_hardware_description_has_no_truth_and_a_bag_without_one_no_laps(two_laps, tmp_path):
    scenario, run = two_laps
    assert 'sim' not in json.loads(scenario.description_json(plant='hardware'))
    with pytest.raises(ValueError, match="plant must be 'sim' or 'hardware'"):
        scenario.description_json(plant='board')
    bag = BagWriter(tmp_path / 'bare')
    for k in range(50):
        for topic, msgtype, msg in _messages(run, k):
            bag.add_topic(topic, msgtype)
            bag.write(topic, T0 + k * 5_000_000, _cdr(msg, msgtype))
    bag.close()
    loaded = load_bag(tmp_path / 'bare')
    assert loaded.laps is None and loaded.truth == {}
    assert len(compute_metrics(loaded, MODEL).laps) == 1  # the whole run, one lap
    # A description this version cannot plan: no laps, and the reason kept (analyse prints it).
    bag = BagWriter(tmp_path / 'unplannable')
    for k in range(50):
        for topic, msgtype, msg in _messages(run, k):
            bag.add_topic(topic, msgtype)
            bag.write(topic, T0 + k * 5_000_000, _cdr(msg, msgtype))
    bag.set_custom_data(RUN_DESCRIPTION_KEY, json.dumps({'planner': {'repeat': 2, 'sides': 2}}))
    bag.close()
    loaded = load_bag(tmp_path / 'unplannable')
    assert loaded.laps is None
    assert 'sides' in loaded.completeness.run_description_error


def test_the_report_plots_the_estimates_and_tables_the_laps(two_laps, tmp_path):
    from vsfuzzy_analysis.report import lap_table, run_sections

    _, run = two_laps
    run.estimates = {'payload_mass': np.linspace(0.0, 3.7, 10)}
    run.estimates_t = np.linspace(0.0, run.t[-1], 10)
    m = compute_metrics(run, MODEL)
    rows = lap_table([m])
    assert [r[1] for r in rows[1:]] == ['1', '2']
    assert 'payload_mass' in rows[2][-1]
    sections = run_sections([run], [m], MODEL, tmp_path, 'two laps')
    assert sections[1][0] == 'Laps and model estimates'
    assert (tmp_path / 'estimates.png').stat().st_size > 10_000


def test_the_tracking_bench_runs_known_options_and_names_the_unknown(capsys):
    from vsfuzzy_experiments.tracking import CASES, print_rows, tracking_rows

    hexagon = [c for c in CASES if c[0][0] == 'hexagon 400']
    cases = [hexagon[0], hexagon[1]]  # nominal, payload not in the model
    options = (
        ('feedforward.coulomb_band=0.05', {'feedforward.coulomb_band': 0.05}),
        ('feedforward.coulomb_band=0.1', {'feedforward.coulomb_band': 0.1}),
        ('band + observer', {'feedforward.coulomb_band': 0.1, 'observer': 'model'}),
    )
    rows, skipped = tracking_rows(MODEL, cases=cases, laws=('pid',), options=options, laps=2)
    assert skipped == ['band + observer (no parameter observer)']
    assert [r.option for r in rows[:3]] == [
        'as shipped',
        'feedforward.coulomb_band=0.05',
        'feedforward.coulomb_band=0.1',
    ]
    nominal, payload = rows[0], rows[3]
    assert nominal.laps == 1 and payload.laps == 2 and payload.last_lap
    assert nominal.floor == pytest.approx(0.00156, 0.01)
    # The shipped laws read the middle of the count (resolver.unbiased): their measured ISE has the
    # floor of that grid (0.00107 on this hexagon), below the whole counts' floor.
    assert nominal.measured_floor == pytest.approx(0.00107, 0.01)
    assert nominal.ise_measured >= nominal.measured_floor
    assert payload.ise_true > 10 * nominal.ise_true  # the payload the model is not told of
    print_rows(rows, skipped)
    out = capsys.readouterr().out
    assert 'skipped option band + observer (no parameter observer): the controller does not' in out
    assert 'last lap' in out


def test_the_tracking_rows_print_the_estimates_at_the_end_of_each_lap_beside_the_truth():
    from vsfuzzy_experiments.tracking import print_rows, TrackingRow

    row = TrackingRow(
        'hexagon 400',
        'payload 3.76 kg not in the model',
        True,
        'pid',
        'identification=payload',
        0.002,
        0.003,
        0.0026,
        0.0018,
        2,
        {'true': 0.0005, 'measured': 0.0016, 'floor': 0.0016},
        [{'payload_mass': 3.5}, {'payload_mass': 3.785}],
        {'payload_mass': 3.76},
    )
    lines = []
    print_rows([row], [], out=lines.append)
    assert any('0.00200' in line and '0.77' in line and '0.31x' in line for line in lines), lines
    assert lines[-1].strip() == 'estimates at the end of lap 2: payload_mass 3.785 (truth 3.76)'
