"""
Compare the tuned laws on one objective, with its noise beside every difference.

    ros2 run vsfuzzy_tuning compare [--configs DIR] [--fronts FILE ...] [--out DIR]

Every tuned configuration in ``--configs`` (default: the shipped ones, share/vsfuzzy_controller/
config/tuned: ``LAW.yaml`` and ``LAW-feedforward.yaml``) is scored on the training objective of
the tuner (vsfuzzy_tuning.objective) and re-scored at ten points within +-1 % of its parameters:
the spread is the objective's noise.  The laws are ranked; a difference smaller than the noise of
the two (the root of the sum of their variances) is called a tie.  Every configuration also runs
the held-out cases (the eight polygon cases and the impact, never tuned on; with feedforward the
payload cases also with the payload not in the model), each checked against the budget and
flagged where it is exceeded, and the headline figures (true and measured ISE) are printed beside
the exact floor of the reading.

``--fronts``: journal files of Pareto studies (``scripts/tune --pareto``) or a fronts.json this
command wrote: every law's front, with and without feedforward, on one figure, and which law
dominates at which torque rate.  The report (Markdown and HTML, and compare.json with every
figure) goes to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import sys
import time

import numpy as np

from .objective import Evaluator, FEEDFORWARD, HELD_OUT, Settings, TRAINING
from .report import evaluate_configuration, measure_table, objective_noise
from .space import LAWS, point_of, search_space

__all__ = ['configurations', 'rank', 'load_fronts', 'dominance', 'front_table', 'main']

FRONTS_TITLE = 'Pareto fronts: tracking against torque rate, the same trials for every law'
HEADLINE = (('square_200', None), ('hexagon_400', 'none'), ('hexagon_400', 'paper'))
# The headline table's columns: the true ISE over the exact floor, the measured ISE beside.
HEADLINE_COLUMNS = [
    'law',
    'case',
    'true ISE [mm^2 s]',
    'exact floor',
    'x floor',
    'measured ISE',
    'its floor',
    'budget',
]


def shipped_folder() -> Path:
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory('vsfuzzy_controller')) / 'config' / 'tuned'


def configurations(folder: Path) -> list[tuple[str, str, dict]]:
    """Return (law, feedforward, controller values) of every tuned file in ``folder``."""
    from vsfuzzy_params import load_parameter_file

    out = []
    for ff in FEEDFORWARD:
        for law in LAWS:
            path = folder / (law + ('-feedforward' if ff == 'model' else '') + '.yaml')
            if path.exists():
                values = load_parameter_file(path, 'controller')
                values.pop('feedforward.mode', None)  # the evaluator adds it, with the payload
                values.pop('feedforward.payload', None)
                out.append((law, ff, values))
    return out


def label(law: str, ff: str) -> str:
    return law + (' + feedforward' if ff == 'model' else '')


def rank(entries: list[dict]) -> list[list[str]]:
    """
    Return the ranking table: each entry beside the next better one, the noise of the difference.

    ``entries``: dicts with ``label``, ``objective`` and ``noise`` (a standard deviation).
    """
    ordered = sorted(entries, key=lambda e: e['objective'])
    rows = [['rank', 'law', 'objective', 'noise (sd)', 'behind the one above', 'noise of it', '']]
    for i, e in enumerate(ordered):
        if i == 0:
            rows.append(
                ['1', e['label'], f'{e["objective"]:.4g}', f'{e["noise"]:.2g}', '', '', '']
            )
            continue
        above = ordered[i - 1]
        diff = e['objective'] - above['objective']
        noise = math.hypot(e['noise'], above['noise'])
        rows.append(
            [
                str(i + 1),
                e['label'],
                f'{e["objective"]:.4g}',
                f'{e["noise"]:.2g}',
                f'{diff:.3g}',
                f'{noise:.2g}',
                'tie' if diff < noise else 'worse',
            ]
        )
    return rows


def load_fronts(paths: list[Path]) -> dict[str, list[tuple[float, float]]]:
    """Return {label: [(torque-rate ratio, objective)]} of every Pareto study in the files."""
    import optuna

    from .trials import pareto_front
    from .tuner import IDENTITY_KEY, storage_for

    fronts: dict[str, list[tuple[float, float]]] = {}
    for path in paths:
        if path.suffix == '.json':
            for key, points in json.loads(path.read_text()).items():
                fronts[key] = [tuple(p) for p in points]
            continue
        storage = storage_for(str(path))
        for summary in optuna.get_all_study_summaries(storage):
            study = optuna.load_study(study_name=summary.study_name, storage=storage)
            identity = study.user_attrs.get(IDENTITY_KEY, {})
            if not identity.get('pareto'):
                continue
            front = pareto_front(study)
            key = label(identity['law'], identity['feedforward'])
            fronts[key] = [(float(t.values[1]), float(t.values[0])) for t in front]
    return fronts


def dominance(fronts: dict[str, list[tuple[float, float]]]) -> list[tuple[float, float, str]]:
    """
    Return (from, to, label): the law with the lowest objective at each torque-rate ratio.

    At a ratio r, each front's best point at a ratio of at most r; the stretches where one law
    leads, from the smallest ratio any front reaches.
    """
    points = sorted({r for f in fronts.values() for r, _ in f})
    out: list[tuple[float, float, str]] = []
    for r in points:
        best = {k: min((v for x, v in f if x <= r), default=math.inf) for k, f in fronts.items()}
        leader = min(best, key=best.get)
        if out and out[-1][2] == leader:
            out[-1] = (out[-1][0], r, leader)
        else:
            out.append((r, r, leader))
    return out


def front_table(fronts, ratios=(0.05, 0.1, 0.2, 0.5, 1.0), margin: float = 0.1):
    """
    Return rows: at each torque-rate ratio, every law's best objective and who leads.

    Laws within ``margin`` (relative) of the best share the lead: the fronts come from one study
    each, and two studies of one law differ by more than that.
    """
    keys = sorted(fronts)
    rows = [['torque rate / budget', *keys, 'leads (within 10 %)']]
    for r in ratios:
        best = {k: min((v for x, v in fronts[k] if x <= r), default=math.inf) for k in keys}
        low = min(best.values())
        leaders = [k for k in keys if best[k] <= low * (1 + margin)] if math.isfinite(low) else []
        rows.append(
            [
                f'{r:g}',
                *(f'{best[k]:.4g}' if math.isfinite(best[k]) else '—' for k in keys),
                ', '.join(leaders) or '—',
            ]
        )
    return rows


def main(args=None) -> int:
    o = _parser().parse_args(sys.argv[1:] if args is None else args)
    from scara_model import load_model
    from vsfuzzy_analysis.report import write_report

    o.out = o.out or Path(os.environ.get('VSFUZZY_BAGS', 'bags')) / 'compare'
    folder = o.configs or shipped_folder()
    configs = configurations(folder)
    if not _inputs_usable(configs, folder, o.fronts):
        return 2
    t0 = time.monotonic()
    entries, held, headline = _evaluate(configs, load_model(), held_out=not o.no_held_out)
    ranking = rank(entries)
    pairs = _pair_table(entries)
    o.out.mkdir(parents=True, exist_ok=True)
    sections = _sections(ranking, pairs, headline, held)
    fronts = load_fronts(o.fronts) if o.fronts else {}
    table = _add_fronts(sections, fronts, o.out) if fronts else None
    _write_json(o.out / 'compare.json', entries, held)
    paths = write_report(
        o.out,
        'The tuned laws compared',
        sections,
        [],
        f'{len(configs)} configurations from {folder}; {time.monotonic() - t0:.0f} s.',
    )
    _print_summary(ranking, pairs, headline, table)
    print(f'\nreport: {paths["html"]}')
    return 0


def _parser() -> argparse.ArgumentParser:
    """Return the command line of ``compare``."""
    parser = argparse.ArgumentParser(
        prog='compare',
        description=__doc__.split('\n\n')[0],
        epilog='\n\n'.join(__doc__.split('\n\n')[1:]),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument('--configs', type=Path, default=None, help='folder of tuned files')
    parser.add_argument('--fronts', type=Path, nargs='*', default=[], help='Pareto studies')
    parser.add_argument(
        '--out', type=Path, default=None, help='report folder (default bags/compare)'
    )
    parser.add_argument(
        '--no-held-out', action='store_true', help='the training objective and noise only'
    )
    return parser


def _inputs_usable(configs: list, folder: Path, fronts: list[Path]) -> bool:
    """Return whether there is a configuration and every front file exists (else say why)."""
    if not configs:
        print(
            f'error: no tuned configuration (LAW.yaml, LAW-feedforward.yaml) in {folder}',
            file=sys.stderr,
        )
        return False
    for path in fronts:
        if not path.is_file():
            print(f'error: --fronts {path}: no such file', file=sys.stderr)
            return False
    return True


def _evaluate(configs, model, *, held_out: bool) -> tuple[list[dict], list, list[list[str]]]:
    """
    Score every configuration: its objective and noise, and with ``held_out`` its cases.

    Returns the entries (one per configuration), the held-out rows per label and the headline
    rows (square 200 and hexagon 400 beside their floors).
    """
    evaluators: dict[tuple[str, str], Evaluator] = {}
    entries, held, headline = [], [], []
    for law, ff, values in configs:
        print(f'  {label(law, ff)}: objective and noise ...', file=sys.stderr, flush=True)
        # A file tuned with identification is scored on the objective it was tuned on.
        ident = values.get('identification.mode', 'none') if ff == 'model' else 'none'
        if (ff, ident) not in evaluators:
            settings = Settings(feedforward=ff, identification=ident)
            evaluators[ff, ident] = Evaluator(settings, model)
        ev = evaluators[ff, ident]
        dims = search_space(law, model, feedforward=ff == 'model', identification=ident != 'none')
        point = point_of(law, dims, values)
        score = ev.score({**values})
        noise = objective_noise(ev, law, dims, point)
        entries.append(
            {
                'label': label(law, ff),
                'law': law,
                'feedforward': ff,
                'objective': score.objective,
                'noise': float(np.std(noise)),
                'feasible': score.feasible,
                'details': score.details,
            }
        )
        if held_out:
            rows = evaluate_configuration(
                values, TRAINING[:1] + HELD_OUT, feedforward=ff, evaluator=ev
            )
            held.append((label(law, ff), rows))
            headline += [
                _headline_row(label(law, ff), r)
                for r in rows
                if r['case'].startswith(('square_200', 'hexagon_400'))
            ]
    return entries, held, headline


def _headline_row(name: str, r: dict) -> list[str]:
    """Return one row of the headline table (:data:`HEADLINE_COLUMNS`) for a case's row."""
    return [
        name,
        r['case'],
        f'{r["ise"]:.4g}',
        f'{r["floor"]:.4g}',
        f'{r["ise"] / r["floor"]:.2f}',
        f'{r["ise_measured"]:.4g}',
        '—' if r['measured_floor'] is None else f'{r["measured_floor"]:.4g}',
        'EXCEEDED: ' + ', '.join(r['over_budget']) if r['over_budget'] else 'within',
    ]


def _pair_table(entries: list[dict]) -> list[list[str]]:
    """Return the table of each variable-structure law against the fuzzy PD (same feedforward)."""
    pairs = [['pair', 'VS objective', 'fuzzy PD objective', 'difference', 'noise of it', '']]
    by = {(e['law'], e['feedforward']): e for e in entries}
    for ff in FEEDFORWARD:
        for law in ('vsfuzzy', 'vsfuzzy_soft'):
            a, b = by.get((law, ff)), by.get(('fuzzy_pd', ff))
            if a and b:
                diff = a['objective'] - b['objective']
                noise = math.hypot(a['noise'], b['noise'])
                verdict = 'better' if diff < -noise else 'tie' if diff <= noise else 'WORSE'
                pairs.append(
                    [
                        f'{label(law, ff)} vs {label("fuzzy_pd", ff)}',
                        f'{a["objective"]:.4g}',
                        f'{b["objective"]:.4g}',
                        f'{diff:+.3g}',
                        f'{noise:.2g}',
                        verdict,
                    ]
                )
    return pairs


def _sections(ranking, pairs, headline, held) -> list[tuple]:
    """Return the report's sections: ranking, pairs, headline figures, each law's cases."""
    sections = [
        (
            'Ranking on the training objective',
            'A difference below its noise is a tie.',
            ranking,
            [],
        ),
        ('The variable-structure laws against the fuzzy PD they contain', '', pairs, []),
    ]
    if headline:
        sections.append(
            (
                'Headline figures beside the exact floor (in-process, nominal plant)',
                'hexagon_400_payload3.76: the payload in the model; "payload not in the model": '
                'the feedforward without it.',
                [HEADLINE_COLUMNS] + headline,
                [],
            )
        )
    for name, rows in held:
        sections.append(
            (f'{name}: square 200 and the held-out cases', '', measure_table(rows), [])
        )
    return sections


def _add_fronts(sections: list[tuple], fronts: dict, out: Path) -> list[list[str]]:
    """Write fronts.json and the fronts' plot, add their section; return the fronts' table."""
    from vsfuzzy_analysis.report import plot_fronts

    (out / 'fronts.json').write_text(json.dumps(fronts, indent=1))
    table = front_table(fronts)
    lead = dominance(fronts)
    text = (
        "Each front's best objective at a torque-rate ratio of at most the first column; "
        'the lowest, point by point: '
        + '; '.join(f'{a:.3g}-{b:.3g}x the budget: {k}' for a, b, k in lead)
    )
    sections.append(
        ('Pareto fronts', text, table, [plot_fronts(fronts, out / 'fronts.png', FRONTS_TITLE)])
    )
    return table


def _write_json(path: Path, entries: list[dict], held: list) -> None:
    """Write the configurations' figures (without the details) and the held-out cases."""
    path.write_text(
        json.dumps(
            {
                'configurations': [
                    {k: v for k, v in e.items() if k != 'details'} for e in entries
                ],
                'cases': dict(held),
            },
            indent=1,
        )
    )


def _print_summary(ranking, pairs, headline, fronts_table) -> None:
    """Print the ranking, the pairs, the headline figures and the fronts' table."""
    from vsfuzzy_analysis.report import text_table

    print('Ranking (training objective; noise = sd at +-1 % of the parameters)')
    print(text_table(ranking))
    print('\n' + text_table(pairs))
    if headline:
        print('\n' + text_table([HEADLINE_COLUMNS] + headline))
    if fronts_table is not None:
        print('\nPareto fronts: the best objective at a torque-rate ratio of at most')
        print(text_table(fronts_table))


if __name__ == '__main__':
    raise SystemExit(main())
