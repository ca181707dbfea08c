"""
The benchmarks of every package (scripts/bench): vsfuzzy_experiments' sections and the tuner's.

tuner       trials per minute per core of the fair tuner (one worker, the default robust
            objective), for every law, without and with the model's feedforward
"""

from __future__ import annotations

from pathlib import Path
import sys
import tempfile
import time

from vsfuzzy_experiments import bench as experiments_bench

from .objective import FEEDFORWARD
from .space import LAWS
from .tuner import make_study, TuneSettings, worker_main

__all__ = ['bench_tuner', 'main']


def bench_tuner(trials: int = 20) -> None:
    print(
        f'\n== tuner: {trials} trials per law, one worker (one core), robust objective (4 '
        'scenarios x 3 plants)'
    )
    for law in LAWS:
        for ff in FEEDFORWARD:
            with tempfile.TemporaryDirectory() as tmp:
                settings = TuneSettings(law=law, trials=trials, jobs=1, feedforward=ff)
                storage = str(Path(tmp) / 's.journal')
                t0 = time.monotonic()
                worker_main(settings, storage, 'bench', 0)
                wall = time.monotonic() - t0
                n = len(make_study(settings, storage, 'bench').trials)
            rate = n / wall * 60.0
            what = f'`{law}`' + (' with feedforward' if ff == 'model' else '')
            experiments_bench.row(
                f'fair tuner, {what}, one worker',
                f'{rate:.0f} trials/min per core (300 trials with 2 cores: '
                f'{300 / (2 * rate):.1f} min)',
                '< 15 min',
            )
            print(
                f'  {law:12s} feedforward {ff:5s} {rate:6.1f} trials/min per core -> 300 trials '
                f'on 2 cores in about {300 / (2 * rate):4.1f} min'
            )
    print('  target: 300 trials with --jobs 2 in under 15 minutes')


def main(args=None) -> int:
    return experiments_bench.main(
        sys.argv[1:] if args is None else args,
        extra={'tuner': bench_tuner},
        doc='\n\n' + __doc__.split('\n\n', 1)[1],
    )


if __name__ == '__main__':
    raise SystemExit(main())
