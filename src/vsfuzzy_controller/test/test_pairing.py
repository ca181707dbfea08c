"""
The controller's input rules (pure).

Lock-step pairing, reference buffer, plausibility, and laws that stay finite and within the torque
limits whatever they are fed.
"""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import pytest
from scara_model import IntervalNodes, load_model
from vsfuzzy_controller.pairing import (
    DUPLICATE,
    InputGuard,
    InputRejected,
    LockstepPairing,
    RecentByStamp,
    ReferenceBuffer,
)
from vsfuzzy_controller.settings import build_controller, default_parameters, input_guard

T_NS = 5_000_000
WINDOW = 400
MODEL = load_model()


def test_a_future_stamp_is_rejected_and_good_samples_pair_on():
    p = LockstepPairing(WINDOW, T_NS)
    assert p.add_state(0, 's0') is None
    assert p.add_reference(0, 'r0').stamp == 0
    far = 2_000_000_000 * 1_000_000_000  # sec = 2e9
    with pytest.raises(InputRejected, match='pairing window'):
        p.add_state(far, 'bogus')
    with pytest.raises(InputRejected, match='pairing window'):
        p.add_reference(far + T_NS, 'bogus')
    for k in range(1, 51):  # the next 50 good samples all pair
        assert p.add_reference(k * T_NS, f'r{k}') is None
        pair = p.add_state(k * T_NS, f's{k}')
        assert (pair.stamp, pair.state, pair.reference) == (k * T_NS, f's{k}', f'r{k}')
    with pytest.raises(InputRejected, match='not after'):
        p.add_state(3 * T_NS, 'old')
    assert p.add_state(50 * T_NS, 's50 again') == DUPLICATE  # re-published: answered again


def test_unpaired_entries_are_bounded_by_the_window():
    p = LockstepPairing(5, T_NS)
    for k in range(20):
        p.add_state(k * T_NS, k)
    assert len(p.states) == 5 and p.dropped == 15


@st.composite
def lockstep_with_garbage(draw):
    n = draw(st.integers(1, 60))
    events = []
    for k in range(n):
        good = [('state', k * T_NS, f's{k}'), ('reference', k * T_NS, f'r{k}')]
        if draw(st.booleans()):
            good.reverse()
        for g in good:
            for _ in range(draw(st.integers(0, 3))):
                kind = draw(st.sampled_from(['state', 'reference']))
                where = draw(
                    st.sampled_from(['far', 'just_past_window', 'past', 'sec2e9', 'negative'])
                )
                last = (k - 1) * T_NS
                stamp = {
                    'far': last + draw(st.integers(WINDOW + 1, 10**9)) * T_NS,
                    'just_past_window': last + (WINDOW + 1) * T_NS,
                    'past': draw(st.integers(-(10**12), max(last, 0))) if k > 0 else -T_NS,
                    'sec2e9': 2 * 10**18,
                    'negative': -(10**15),
                }[where]
                if k == 0 and where != 'sec2e9':
                    stamp = -T_NS * draw(st.integers(1, 10**6))  # nothing answered yet
                events.append((kind, stamp, 'bad'))
                if draw(st.integers(0, 9)) == 0:  # now and then the same stamp on both topics
                    events.append(
                        ({'state': 'reference', 'reference': 'state'}[kind], stamp, 'bad')
                    )
            events.append(g)
    return n, events


@settings(max_examples=300, deadline=None)
@given(lockstep_with_garbage())
def test_no_sequence_of_bad_messages_stops_good_samples_from_pairing(case):
    n, events = case
    p = LockstepPairing(WINDOW, T_NS)
    answered = []
    for kind, stamp, item in events:
        try:
            out = (p.add_state if kind == 'state' else p.add_reference)(stamp, item)
        except InputRejected:
            # a good one only after a bogus pair re-anchored: its partner re-anchors back
            continue
        if out is not None and out != DUPLICATE:
            answered.append(out)
    # A bad pair (the same bogus stamp on both topics) may be answered too (the plant ignores a
    # command for a sample it is not at), but never mixed with a good message, and every good
    # sample is answered, in order.
    good = [
        (a.stamp, a.state, a.reference)
        for a in answered
        if a.state != 'bad' or a.reference != 'bad'
    ]
    assert good == [(k * T_NS, f's{k}', f'r{k}') for k in range(n)]


def test_reference_buffer_interpolates_and_refuses_stale_or_backwards():
    b = ReferenceBuffer()
    assert b.at(0, 0.05, True) is None
    b.add(0, (0.0, 0.0), (1.0, 1.0))
    b.add(10 * T_NS, (1.0, 2.0), (1.0, 1.0))
    pos, vel, stamp = b.at(5 * T_NS, 0.05, True)
    assert pos == pytest.approx((0.5, 1.0)) and stamp == 5 * T_NS
    assert b.at(10 * T_NS + 60_000_000, 0.05, True) is None  # 60 ms old
    with pytest.raises(InputRejected):
        b.add(T_NS, (0.0, 0.0), (0.0, 0.0))


def test_plausibility_rejects_what_no_arm_produces():
    g = input_guard(default_parameters(), MODEL)
    g.check_state((3.5, 0.0), (0.0, 0.0))  # within the margin
    for pos, vel in (
        ((1e300, 0.0), (0.0, 0.0)),
        ((0.0, 0.0), (0.0, 60.0)),
        ((math.nan, 0.0), (0.0, 0.0)),
    ):
        with pytest.raises(InputRejected):
            g.check_state(pos, vel)
    g.check_reference((1.0, 1.0), (0.0, 0.0))
    with pytest.raises(InputRejected, match='outside its limits'):
        g.check_reference((100.0, 0.0), (0.0, 0.0))
    with pytest.raises(ValueError):
        InputGuard([(-1, 1), (-1, 1)], (1, 1), speed_factor=0.5)


ABSURD = [1e308, -1e308, math.inf, -math.inf, math.nan, 1.7e308, 0.0, 1e-300]
LAWS = [
    {'controller': 'vsfuzzy'},
    {'controller': 'fuzzy_pd'},
    {'controller': 'vsfuzzy', 'surface': 'direct'},
    {'controller': 'vsfuzzy', 'error_rate_source': 'velocity'},
    *(
        {'controller': 'pid', 'pid.anti_windup': aw, 'pid.derivative': d}
        for aw in ('conditional', 'back_calculation', 'none')
        for d in ('error', 'measurement')
    ),
]


@pytest.mark.parametrize('values', LAWS, ids=lambda v: '-'.join(str(x) for x in v.values()))
def test_every_law_returns_finite_torques_within_the_limits_for_any_input(values):
    law = build_controller(values, MODEL)
    limits = MODEL.torque_limits
    import itertools
    import random

    rng = random.Random(7)
    samples = [tuple(rng.choice(ABSURD) for _ in range(8)) for _ in range(400)]
    samples += [tuple(v for _ in range(8)) for v in ABSURD]
    for k, s in enumerate(
        itertools.chain(samples, [(0.1, 0.0, 0.0, 0.0, 0.2, 0.1, 0.0, 0.0)] * 5)
    ):
        tau = law.step(s[0:2], s[2:4], s[4:6], s[6:8], None if k % 3 else 0.005)
        for j in (0, 1):
            assert math.isfinite(tau[j]) and abs(tau[j]) <= limits[j], (values, s, tau)
    # After the garbage a sane sample gives a sane, finite answer (no NaN kept in the state).
    tau = law.step((0.1, 0.1), (0.0, 0.0), (0.1, 0.1), (0.0, 0.0))
    assert all(math.isfinite(t) for t in tau)


def test_recent_intervals_give_the_reference_its_own_interval_and_never_an_old_one():
    def nodes(x):
        return IntervalNodes((0.0025,), (1.0,), ((x, 0.0),), ((0.0, 0.0),), ((0.0, 0.0),))

    recent = RecentByStamp(size=3)
    for k in range(5):
        recent.add(k * T_NS, nodes(float(k)))
    assert recent.at(4 * T_NS, T_NS).position[0][0] == 4.0  # its own stamp
    assert recent.at(4 * T_NS + T_NS // 2, T_NS).position[0][0] == 4.0  # inside its interval
    assert recent.at(5 * T_NS, T_NS) is None  # a sample late: the interval is another sample's
    assert recent.at(1 * T_NS, T_NS) is None  # pushed out of the bounded history
    assert len(recent.items) == 3
