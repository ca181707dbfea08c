"""The planner core: LSPB timing, polygons, IK references, joint moves, validation."""

import math

import numpy as np
from path_planner.trajectory import (
    LspbProfile,
    PathError,
    plan_cartesian,
    plan_joint_moves,
    poly7,
    preset_vertices,
    regular_polygon,
    Timing,
)
import pytest
from scara_model import forward_kinematics, load_model

T = 0.005


@pytest.fixture(scope='module')
def model():
    return load_model()


def test_side_time_is_4d_over_3v():
    for d, v in [(0.2, 0.2), (0.1, 0.4), (0.3, 0.05)]:
        prof = LspbProfile(d, v, 1 / 6, 1 / 6)
        assert prof.duration == pytest.approx(4 * d / (3 * v))


def test_speed_profile_peaks_is_continuous_and_integrates_to_the_side():
    prof = LspbProfile(0.2, 0.2, 1 / 6, 1 / 6)
    t = np.linspace(0, prof.duration, 200001)
    s, sd = prof.evaluate(t)
    assert sd.max() == pytest.approx(0.2)
    assert np.max(np.abs(np.diff(sd))) < 1e-4  # no jump in speed
    assert np.trapezoid(sd, t) == pytest.approx(0.2, rel=1e-6)
    assert s[-1] == pytest.approx(0.2) and sd[0] == 0.0 and sd[-1] == pytest.approx(0.0, abs=1e-12)
    # The phases lie where the paper puts them: 1/6 of the length accelerating, 2/3 cruising.
    assert prof.evaluate(prof.t_accel)[0] == pytest.approx(0.2 / 6)
    assert prof.evaluate(prof.t_accel + prof.t_cruise)[0] == pytest.approx(0.2 * 5 / 6)


def test_presets_match_design(model):
    sq = preset_vertices('square')
    assert sq.shape == (4, 2)
    assert np.allclose(sq.mean(axis=0), (0.35, 0.0))
    assert np.allclose(np.hypot(*np.diff(np.vstack([sq, sq[:1]]), axis=0).T), 0.2)
    assert np.allclose(sq[0], (0.25, -0.1)) and np.allclose(sq[1], (0.45, -0.1))
    tri = preset_vertices('triangle')
    assert np.allclose(np.hypot(*np.diff(np.vstack([tri, tri[:1]]), axis=0).T), 0.2)
    hexa = preset_vertices('hexagon')
    assert np.allclose(np.hypot(*np.diff(np.vstack([hexa, hexa[:1]]), axis=0).T), 0.1)
    with pytest.raises(PathError, match='unknown preset'):
        preset_vertices('circle')
    assert np.allclose(
        regular_polygon(4, (0, 0), circumradius=1.0)[0], (-math.sqrt(0.5), -math.sqrt(0.5))
    )


@pytest.fixture(scope='module')
def square(model):
    return plan_cartesian(model, preset_vertices('square'), Timing(v_max=0.2), name='square')


def test_square_timing_and_vertices(square):
    side = 4 * 0.2 / (3 * 0.2)
    assert square.vertex_times == pytest.approx(side * np.arange(1, 5))
    assert square.duration == pytest.approx(4 * side + 0.5, abs=T)
    # Every vertex reached at rest: the samples around each arrival are slow and on the vertex.
    verts = np.vstack([square.vertices[1:], square.vertices[:1]])
    for tv, v in zip(square.vertex_times, verts):
        k = int(round(tv / T))
        assert np.hypot(*square.vxy[k]) < 3 * 0.2 / (2 * 0.2 / 6 / 0.2 * 1.0) * T + 1e-9
        assert np.hypot(*(square.xy[k] - v)) < 1e-5
    assert np.allclose(square.xy[-1], square.vertices[0]) and np.allclose(square.vxy[-1], 0.0)
    assert np.max(np.hypot(square.vxy[:, 0], square.vxy[:, 1])) == pytest.approx(0.2)


def test_ik_references_are_continuous_and_consistent(model, square):
    assert np.max(np.abs(np.diff(square.theta, axis=0))) < 0.01
    x, y = forward_kinematics(model, square.theta[:, 0], square.theta[:, 1])
    assert np.max(np.hypot(x - square.xy[:, 0], y - square.xy[:, 1])) < 1e-12
    assert np.all(np.sin(square.theta[:, 1]) > 0)  # elbow branch +1 throughout


def test_jacobian_rates_agree_with_finite_differences(square):
    fd = np.gradient(square.theta, T, axis=0)
    # Away from the speed profile's kinks (acceleration jumps), central differences are O(T^2).
    assert np.median(np.abs(fd - square.omega)) < 1e-4
    assert np.max(np.abs(fd - square.omega)) < 0.02


def test_elbow_branches_mirror(model):
    up = plan_cartesian(model, preset_vertices('triangle'), Timing(v_max=0.2), elbow=1)
    down = plan_cartesian(model, preset_vertices('triangle'), Timing(v_max=0.2), elbow=-1)
    assert np.allclose(up.xy, down.xy)
    assert np.allclose(up.theta[:, 1], -down.theta[:, 1])


def test_approach_move_dwell_and_repeat(model):
    verts = preset_vertices('square')
    ref = plan_cartesian(model, verts, Timing(v_max=0.2, dwell=0.1), start=(0.35, 0.0), repeat=2)
    approach = math.hypot(0.35 - 0.25, 0.1)
    side = 4 * 0.2 / 0.6
    assert ref.vertex_times[0] == pytest.approx(4 * approach / 0.6)
    assert len(ref.vertex_times) == 9
    assert ref.vertex_times[-1] == pytest.approx(4 * approach / 0.6 + 8 * side + 8 * 0.1)
    assert np.allclose(ref.xy[0], (0.35, 0.0)) and ref.segment[0] == -1


def test_hexagon_at_400_is_valid(model):
    ref = plan_cartesian(model, preset_vertices('hexagon'), Timing(v_max=0.4))
    assert ref.samples > 100
    for j, spec in enumerate(model.joints):  # the paper: within 20 % of the motors' speeds
        assert np.max(np.abs(ref.omega[:, j])) < 0.2 * spec.speed_limit


def test_polygon_outside_the_workspace(model):
    with pytest.raises(PathError) as err:
        plan_cartesian(model, preset_vertices('square', centre=(0.5, 0.0)), Timing())
    assert err.value.kind == 'reach' and err.value.side == 0
    assert 'side 0' in str(err.value) and 'beyond the outer reach' in str(err.value)


def test_polygon_through_the_singularity(model):
    # A side that runs straight through the base (r = 0 < inner reach 0.07 m).
    with pytest.raises(PathError) as err:
        plan_cartesian(
            model, [(0.2, 0.0), (-0.2, 0.0), (0.0, 0.3)], Timing(), singularity_margin=0.01
        )
    assert err.value.kind in ('reach', 'singularity') and err.value.side == 0
    # Grazing the outer boundary within the margin.
    with pytest.raises(PathError, match='from the singular workspace boundary') as err:
        plan_cartesian(
            model, [(0.3, -0.1), (0.565, 0.0), (0.3, 0.1)], Timing(), singularity_margin=0.01
        )
    assert err.value.kind == 'singularity' and err.value.side == 0


def test_polygon_too_fast_for_the_motors(model):
    with pytest.raises(PathError) as err:
        plan_cartesian(model, preset_vertices('square'), Timing(v_max=12.0))
    assert err.value.kind == 'speed' and 'above its limit' in str(err.value)
    assert 'base_joint' in str(err.value) or 'upper_joint' in str(err.value)


def test_bad_inputs(model):
    with pytest.raises(PathError, match='zero length'):
        plan_cartesian(model, [(0.3, 0.0), (0.3, 0.0), (0.4, 0.1)], Timing())
    with pytest.raises(PathError, match='blend fractions'):
        Timing(accel_fraction=0.6, decel_fraction=0.6)
    with pytest.raises(PathError, match='v_max'):
        Timing(v_max=-1)
    with pytest.raises(PathError, match='finite'):
        plan_cartesian(model, [(0.3, math.nan), (0.4, 0.0)], Timing())


@pytest.mark.parametrize('fraction', [0.0, -0.5, 1.5, math.nan, math.inf])
def test_a_speed_fraction_outside_0_1_is_refused_by_both_planners(model, fraction):
    square = preset_vertices('square')
    with pytest.raises(PathError, match=r'speed_fraction must be in \(0, 1\]') as info:
        plan_cartesian(model, square, Timing(), speed_fraction=fraction)
    assert info.value.kind == 'timing'
    with pytest.raises(PathError, match=r'speed_fraction must be in \(0, 1\]') as info:
        plan_joint_moves(model, (0.0, 0.0), [((1.0, 1.0), 1.5, 2.0)], T, speed_fraction=fraction)
    assert info.value.kind == 'timing'


def test_poly7_boundary_conditions():
    s, ds, dds, ddds = poly7(np.array([0.0, 1.0]))
    assert list(s) == [0.0, 1.0]
    assert np.allclose(ds, 0) and np.allclose(dds, 0) and np.allclose(ddds, 0)
    # Derivatives are consistent with finite differences of s.
    tau = np.linspace(0, 1, 10001)
    s, ds, dds, _ = poly7(tau)
    assert np.max(np.abs(np.gradient(s, tau) - ds)) < 1e-3
    assert np.max(np.abs(np.gradient(ds, tau) - dds)) < 1e-2


def test_paper_joint_move(model):
    ref = plan_joint_moves(model, (0.0, 0.0), [((1.0, 1.0), 1.5, 2.0)], T)
    assert ref.duration == pytest.approx(3.5)
    k15 = int(round(1.5 / T))
    assert np.allclose(ref.theta[k15:], 1.0) and np.allclose(ref.omega[k15:], 0.0)
    assert np.allclose(ref.theta[0], 0.0) and np.allclose(ref.omega[0], 0.0)
    assert np.max(ref.omega) == pytest.approx(35 / 16 / 1.5, rel=1e-3)  # peak of ds at tau = 1/2
    with pytest.raises(PathError, match='above its limit'):
        plan_joint_moves(model, (0.0, 0.0), [((3.0, 0.0), 0.1, 0.0)], T)
