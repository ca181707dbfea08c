"""
Analyse recorded runs: metrics, timing health, plots and a report.

    ros2 run vsfuzzy_experiments analyse BAG [BAG ...] [-o OUT_DIR] [--title TEXT]

BAG is a bag directory (metadata.yaml + .mcap) recorded by the project's recorder or by
``ros2 bag record -s mcap`` with the same topics, or a bare .mcap file (also one whose recorder was
killed).  Several bags are compared in one table and overlaid in the plots.

Each bag is checked against the run it claims: the recorder closed it, the planner reported DONE,
it holds as many paired samples as the planned path, the recorder lost nothing, and the sample
timing has no gaps.  Exit codes: 0 every bag complete and healthy; 3 the report is written but a
bag is incomplete (a killed or truncated run), lossy or has timing gaps (each reason is printed); 1
a bag cannot be read; 2 bad options.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

from scara_model import load_model
from vsfuzzy_bag.bagio import BagError
from vsfuzzy_params.cli import new_path

from .metrics import compute_metrics
from .report import lap_table, run_sections, text_table, write_report
from .runs import bag_problems, load_bag


def timing_rows(run) -> list[list[str]]:
    rows = [['topic', 'messages', 'period median [ms]', 'min [ms]', 'max [ms]', 'gaps', 'lost']]
    for t in run.timing:
        rows.append(
            [
                t.topic,
                str(t.count),
                f'{t.period_median * 1e3:.3f}',
                f'{t.period_min * 1e3:.3f}',
                f'{t.period_max * 1e3:.3f}',
                str(t.gaps),
                str(t.lost),
            ]
        )
    return rows


def analyse(bags: list[Path], out_dir: Path, title: str) -> int:
    model = load_model()
    runs = []
    for bag in bags:
        try:
            runs.append(load_bag(bag, sample_time=model.sample_time))
        except BagError as exc:
            print(f'error: {exc}', file=sys.stderr)
            return 1
    metrics = [compute_metrics(r, model) for r in runs]
    out_dir.mkdir(parents=True, exist_ok=True)
    sections = run_sections(runs, metrics, model, out_dir, title)
    print(text_table(sections[0][2]))
    laps = lap_table(metrics)
    if laps:
        print('\n' + text_table(laps))
    unhealthy = 0
    for run in runs:
        rows = timing_rows(run)
        problems = bag_problems(run)
        unhealthy += bool(problems)
        print(
            f'\n{run.name}: {run.samples} samples, '
            + (
                'complete, timing healthy (no gaps, nothing lost)'
                if not problems
                else 'INCOMPLETE OR UNHEALTHY:'
            )
        )
        for p in problems:
            print(f'  - {p}')
        note = run.completeness.run_description_error if run.completeness else ''
        if note:
            print(f'  note: the scenario the bag describes cannot be planned ({note}): no laps')
        text = f'source: {run.source}' + ''.join(f'\n\n**Problem:** {p}' for p in problems)
        sections.append((f'Completeness and timing: {run.name}', text, rows, []))
    paths = write_report(out_dir, title, sections, metrics)
    print(
        f'\nreport: {paths["html"]}  ({paths["md"].name}, {paths["csv"].name}, '
        f'{paths["json"].name}, plots)'
    )
    return 3 if unhealthy else 0


def main(args=None) -> int:
    parser = argparse.ArgumentParser(prog='analyse', description=__doc__.split('\n\n')[0])
    parser.add_argument('bags', nargs='+', type=Path, help='bag directories or .mcap files')
    parser.add_argument(
        '-o', '--output', type=new_path, help='report directory (default: <first bag>.report)'
    )
    parser.add_argument('--title', default='', help='title of the report and plots')
    options = parser.parse_args(sys.argv[1:] if args is None else args)
    out = options.output or options.bags[0].parent / f'{options.bags[0].name}.report'
    title = options.title or ', '.join(b.name for b in options.bags)
    return analyse(options.bags, out, title)


if __name__ == '__main__':
    raise SystemExit(main())
