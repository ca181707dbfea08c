"""
The experiments' figures, pinned: every in-process scenario of the README and the paper tables.

The tests below recompute them and require every number to be bit-identical to
``data/pinned_figures.json`` (floats stored as ``float.hex``; the torque history as a SHA-256).
A refactoring that changes no figure leaves the file alone; a change meant to move a figure
regenerates it deliberately, and says so::

    scripts/env python src/vsfuzzy_experiments/test/test_pinned_figures.py --write
"""

import argparse
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

PINNED = Path(__file__).with_name('data') / 'pinned_figures.json'


def cases():
    """
    (name, scenario) for each pinned run.

    The polygons of the ISE table with the three laws, Table 3's joint moves, soft switching and
    the shipped tuned configurations.
    """
    from vsfuzzy_experiments.experiment import Scenario, tuned_params_file
    from vsfuzzy_experiments.paper import joint_move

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
        s = Scenario.load('square_200').with_controller_params(tuned_params_file(tuned))
        yield f'square_200_tuned_{tuned}', s


def figures(scenario, model) -> dict:
    from vsfuzzy_experiments.experiment import run_in_process
    from vsfuzzy_experiments.metrics import compute_metrics

    run = run_in_process(scenario, model)
    m = compute_metrics(run, model)
    return {
        'ise_mm2s': float(m.ise_mm2s).hex(),
        'steady_state_error': [float(v).hex() for v in m.steady_state_error],
        'torque_sha256': hashlib.sha256(np.ascontiguousarray(run.torque).tobytes()).hexdigest(),
        'true_position_sha256': hashlib.sha256(
            np.ascontiguousarray(run.theta_true).tobytes()
        ).hexdigest(),
    }


def compute() -> dict:
    from scara_model import load_model

    model = load_model()
    return {name: figures(s, model) for name, s in cases()}


EXPECTED = json.loads(PINNED.read_text())


def test_every_pinned_case_is_computed():
    assert sorted(name for name, _ in cases()) == sorted(EXPECTED)


@pytest.mark.parametrize('name', sorted(EXPECTED))
def test_figures_are_bit_identical(name):
    from scara_model import load_model

    scenario = dict(cases())[name]
    assert figures(scenario, load_model()) == EXPECTED[name]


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
