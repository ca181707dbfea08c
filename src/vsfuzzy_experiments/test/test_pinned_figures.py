"""
The experiments' figures, pinned: every in-process scenario of the README and the paper tables.

The tests below recompute them and require every number to match ``data/pinned_figures.json``
within the tolerances of :data:`TOLERANCE`.  A refactoring that changes no figure leaves the file
alone; a change meant to move a figure regenerates it deliberately, and says so::

    scripts/env python src/vsfuzzy_experiments/test/test_pinned_figures.py --write

Why tolerances and not bits: numpy dispatches other SIMD kernels (sin, cos, exp, reductions) on
other CPUs, so the last bits of a figure belong to one CPU.  Measured (2026-12-18, 31 cases): the
pins written on an AVX-512 machine against an AVX2 one differ by at most 3.2e-10 relative in ISE;
a 1e-15 (1 ulp) perturbation of the initial state moves ISE by at most 8.8e-12 relative, the torque
history by 1.6e-11 N m and the position history by 7.8e-15 rad; ``NPY_DISABLE_CPU_FEATURES`` (AVX,
AVX2, FMA3, F16C, SSE4) changed nothing on the AVX2 machine.  No case amplified a last-bit
difference (stick-slip can: an arm that starts exactly on a resolver count boundary moves one
count for -3e-15 rad, 2e-3 relative in ISE — the pinned starts are not perturbed across machines).
The tolerances sit about 1000x above the largest measured spread and far below the smallest
physical change (one resolver count, 1.6e-4 rad, moves ISE by ~1e-3 relative): a change that
moves a figure fails, a change of CPU does not.  Exact equality stays where it is true: inside one
run on one machine (DDS against in-process, a replay against its bag).
"""

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

PINNED = Path(__file__).with_name('data') / 'pinned_figures.json'
# Relative for ISE; absolute for the rest (rad, N m).  See the module docstring.
TOLERANCE = {
    'ise_mm2s': 1e-7,
    'steady_state_error': 1e-10,
    'torque': 1e-7,
    'true_position': 1e-11,
}
HISTORY_POINTS = 64  # samples of each history kept in the file (evenly spaced, ends included)


def cases():
    """
    (name, scenario) for each pinned run.

    The polygons of the ISE table with the three laws, Table 3's joint moves, soft switching and
    the shipped tuned configurations.
    """
    from vsfuzzy_experiments.paper import joint_move
    from vsfuzzy_scenarios.scenario import Scenario, tuned_params_file

    for shape in ('square', 'triangle', 'hexagon'):
        for speed in (200, 400):
            for law in ('fuzzy_pd', 'vsfuzzy', 'pid'):
                yield (
                    f'{shape}_{speed}_{law}',
                    Scenario.load(f'{shape}_{speed}').with_overrides(controller=law),
                )
    for quantise in (True, False):
        for payload in ('none', 'paper'):
            for law in ('fuzzy_pd', 'vsfuzzy'):
                s = joint_move(1.0, law, payload, quantise)
                yield s.name, s
    soft = Scenario.load('square_200')
    soft.controller['switching.mode'] = 'soft'
    yield 'square_200_soft', soft
    for tuned in ('vsfuzzy', 'vsfuzzy_soft', 'fuzzy_pd', 'pid'):
        for suffix in ('', '-feedforward'):
            s = Scenario.load('square_200').with_controller_params(
                tuned_params_file(tuned + suffix)
            )
            yield f'square_200_tuned_{tuned}{suffix}', s
    ff = Scenario.load('hexagon_400').with_overrides(payload='paper', name='hexagon_400')
    ff = ff.with_controller_params(tuned_params_file('pid-feedforward'))
    ff.controller['feedforward.payload'] = 'paper'
    yield 'hexagon_400_payload_tuned_pid-feedforward', ff


def figures(scenario, model) -> dict:
    from vsfuzzy_analysis.metrics import compute_metrics
    from vsfuzzy_scenarios.in_process import run_in_process

    run = run_in_process(scenario, model)
    m = compute_metrics(run, model)
    rows = np.unique(np.linspace(0, run.samples - 1, HISTORY_POINTS).round().astype(int))
    return {
        'ise_mm2s': float(m.ise_mm2s),
        'steady_state_error': [float(v) for v in m.steady_state_error],
        'samples': int(run.samples),
        'history_rows': rows.tolist(),
        'torque': run.torque[rows].tolist(),
        'true_position': run.theta_true[rows].tolist(),
    }


def compute() -> dict:
    from scara_model import load_model

    model = load_model()
    return {name: figures(s, model) for name, s in cases()}


def differences(got: dict, want: dict) -> list[str]:
    """Return what in ``got`` is outside the tolerances of ``want`` (empty when it matches)."""
    out = []
    if got['samples'] != want['samples'] or got['history_rows'] != want['history_rows']:
        return [f'{got["samples"]} samples, pinned {want["samples"]}']
    ise, pinned = got['ise_mm2s'], want['ise_mm2s']
    if abs(ise - pinned) > TOLERANCE['ise_mm2s'] * abs(pinned):
        out.append(f'ISE {ise!r} mm2 s, pinned {pinned!r} (relative {abs(ise / pinned - 1):.2e})')
    for key in ('steady_state_error', 'torque', 'true_position'):
        a, b = np.asarray(got[key]), np.asarray(want[key])
        worst = float(np.max(np.abs(a - b)))
        if worst > TOLERANCE[key]:
            where = np.unravel_index(int(np.argmax(np.abs(a - b))), a.shape)
            out.append(f'{key} differs by {worst:.3e} at {where} (tolerance {TOLERANCE[key]:g})')
    return out


EXPECTED = json.loads(PINNED.read_text())


def test_every_pinned_case_is_computed():
    assert sorted(name for name, _ in cases()) == sorted(EXPECTED)


@pytest.mark.parametrize('name', sorted(EXPECTED))
def test_figures_match_within_the_measured_tolerance(name):
    from scara_model import load_model

    scenario = dict(cases())[name]
    assert differences(figures(scenario, load_model()), EXPECTED[name]) == []


def test_the_tolerances_catch_a_one_count_change():
    """The check is not too loose: one resolver count on one sample of a history fails it."""
    want = EXPECTED['square_200_vsfuzzy']
    got = json.loads(json.dumps(want))
    got['true_position'][10][0] += 1.636e-4
    assert differences(got, want) and not differences(want, want)
    got = json.loads(json.dumps(want))
    got['ise_mm2s'] *= 1.0 + 1e-5
    assert differences(got, want)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--write', action='store_true', help=f'write {PINNED.name}')
    args = parser.parse_args()
    values = compute()
    if args.write:
        PINNED.write_text(json.dumps(values, indent=1, sort_keys=True) + '\n')
        print(f'wrote {len(values)} pinned runs to {PINNED}')
    else:
        print(json.dumps(values, indent=1, sort_keys=True))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
