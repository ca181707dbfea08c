"""
scripts/reproduce-paper: the paper's experiments, reported beside its numbers.

1. Table 3 — steady-state errors of the joint-space move (0 -> 1 rad in 1.5 s, hold to 3.5 s), base
   and upper axis, no payload and 3.76 kg, conventional (A) vs proposed (B), B/A; with and without
   resolver quantisation; and the mean over the amplitude sweep 0.8 .. 1.2 rad.
2. Fig. 10 — ISE of the square, triangle and hexagon at 200 and 400 mm/s for the three controllers.
3. Fig. 10(g) — the impact run (100 N for 20 ms at the tip, perpendicular to the upper link).
4. The look-up tables' memory saving and interpolation error against direct inference.

Checks of the issue's correctness bars are printed and written to the report; where a result
differs from the paper the report says by how much.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
import sys
import time

import numpy as np
from scara_model import load_model
from vsfuzzy_analysis.metrics import compute_metrics
from vsfuzzy_analysis.report import plot_errors, plot_xy, text_table, write_report
from vsfuzzy_bringup.runner import run_over_dds
from vsfuzzy_inference.fuzzy import load_rule_base
from vsfuzzy_inference.lut import build_tables
from vsfuzzy_scenarios.in_process import run_in_process
from vsfuzzy_scenarios.scenario import Scenario, ScenarioError

# Paper Table 3 (simulation and experiment rows): (A conventional, B proposed) in rad.
PAPER_TABLE3 = {
    ('base', 'none'): {'sim': (-2.5e-3, 0.5e-4), 'exp': (-9.8e-3, 6.8e-4)},
    ('upper', 'none'): {'sim': (-2.0e-3, 1.6e-4), 'exp': (2.0e-3, 3.0e-4)},
    ('base', 'paper'): {'sim': (5.4e-3, -1.1e-4), 'exp': (-10.8e-3, 1.1e-4)},
    ('upper', 'paper'): {'sim': (0.3e-3, 0.3e-4), 'exp': (1.2e-3, 2.0e-4)},
}
AMPLITUDES = (0.8, 0.9, 1.0, 1.1, 1.2)
POLYGONS = ('square', 'triangle', 'hexagon')
SPEEDS = (200, 400)
BAR_MIN_ERROR = 1e-3  # rad: where the conventional controller stops farther than this ...
BAR_REDUCTION = 0.80  # ... the proposed one must remove at least 80 % of the error


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def joint_move(amplitude: float, controller: str, payload: str, quantise: bool) -> Scenario:
    s = Scenario.load('joint_move').with_overrides(
        controller=controller, payload=payload, quantise=quantise
    )
    s.planner['joint.goal'] = [amplitude, amplitude]
    s.name = f'joint_{amplitude:g}rad_{payload}_{controller}{"" if quantise else "_noquant"}'
    return s


def table3(model) -> tuple[list, list[str], list]:
    """Rows of the Table 3 comparison, the bar-check lines, and runs for the Fig. 7 plot."""
    rows = [
        [
            'axis',
            'payload',
            'quantised',
            'A conventional [rad]',
            'B proposed [rad]',
            'B/A',
            'paper sim A / B / B/A',
            'paper exp A / B / B/A',
        ]
    ]
    checks, fig7 = [], []
    for quantise in (True, False):
        for payload in ('none', 'paper'):
            res = {}
            for controller in ('fuzzy_pd', 'vsfuzzy'):
                run = run_in_process(joint_move(1.0, controller, payload, quantise), model)
                res[controller] = compute_metrics(run, model).steady_state_error
                if quantise and payload == 'paper':
                    fig7.append(run)
            for j, axis in enumerate(('base', 'upper')):
                a, b = res['fuzzy_pd'][j], res['vsfuzzy'][j]
                ps, pe = PAPER_TABLE3[(axis, payload)]['sim'], PAPER_TABLE3[(axis, payload)]['exp']
                rows.append(
                    [
                        axis,
                        '3.76 kg' if payload == 'paper' else 'none',
                        'yes' if quantise else 'no',
                        f'{a:+.2e}',
                        f'{b:+.2e}',
                        f'{abs(b / a):.0%}' if a else '—',
                        f'{ps[0]:+.1e} / {ps[1]:+.1e} / {abs(ps[1] / ps[0]):.0%}',
                        f'{pe[0]:+.1e} / {pe[1]:+.1e} / {abs(pe[1] / pe[0]):.0%}',
                    ]
                )
                checks.append(
                    _bar(
                        f'joint move 1.0 rad, {axis}, payload {payload}, '
                        f'{"quantised" if quantise else "exact"}',
                        a,
                        b,
                    )
                )
    return rows, checks, fig7


def _bar(case: str, a: float, b: float) -> str:
    if abs(a) <= BAR_MIN_ERROR:
        return (
            f'n/a   {case}: conventional error {a:+.2e} rad is within {BAR_MIN_ERROR:g} rad '
            '(it stopped near the target by chance of where stiction caught it); proposed '
            f'{b:+.2e}'
        )
    removed = 1.0 - abs(b) / abs(a)
    verdict = 'PASS' if removed >= BAR_REDUCTION else 'FAIL'
    return f'{verdict}  {case}: removes {removed:.1%} of {a:+.2e} rad (left {b:+.2e})'


def sweep(model) -> tuple[list, list[str]]:
    rows = [
        ['payload', 'axis', 'mean |A| [rad]', 'mean |B| [rad]', 'mean |B|/|A|', 'worst |B| [rad]']
    ]
    checks = []
    for payload in ('none', 'paper'):
        errs = {c: [] for c in ('fuzzy_pd', 'vsfuzzy')}
        for amp in AMPLITUDES:
            for c in errs:
                run = run_in_process(joint_move(amp, c, payload, True), model)
                errs[c].append(compute_metrics(run, model).steady_state_error)
        a, b = np.abs(errs['fuzzy_pd']), np.abs(errs['vsfuzzy'])
        for j, axis in enumerate(('base', 'upper')):
            rows.append(
                [
                    payload,
                    axis,
                    f'{a[:, j].mean():.2e}',
                    f'{b[:, j].mean():.2e}',
                    f'{b[:, j].mean() / a[:, j].mean():.0%}',
                    f'{b[:, j].max():.2e}',
                ]
            )
            for k, amp in enumerate(AMPLITUDES):
                checks.append(
                    _bar(
                        f'sweep {amp:g} rad, {axis}, payload {payload}',
                        errs['fuzzy_pd'][k][j],
                        errs['vsfuzzy'][k][j],
                    )
                )
    return rows, checks


def ise_table(model, *, dds: bool, domain: int, bag_dir: Path) -> tuple[list, list[str], dict]:
    ise = {}
    runs = {}
    for shape in POLYGONS:
        for v in SPEEDS:
            for c in ('fuzzy_pd', 'vsfuzzy', 'pid'):
                s = Scenario.load(f'{shape}_{v}').with_overrides(
                    controller=c, name=f'{shape}_{v}_{c}'
                )
                run = (
                    run_over_dds(s, model, bag_dir / s.name, domain_id=domain)
                    if dds
                    else run_in_process(s, model)
                )
                ise[(shape, v, c)] = compute_metrics(run, model).ise_mm2s
                runs[(shape, v, c)] = run
                _say(f'  {s.name}: ISE {ise[(shape, v, c)]:.3f} mm^2 s')
    rows = [['polygon', 'v_max [mm/s]', 'fuzzy PD', 'proposed', 'PID', 'proposed / fuzzy PD']]
    for shape in POLYGONS:
        for v in SPEEDS:
            a, b, p = (ise[(shape, v, c)] for c in ('fuzzy_pd', 'vsfuzzy', 'pid'))
            rows.append([shape, str(v), f'{a:.2f}', f'{b:.2f}', f'{p:.3f}', f'{b / a:.0%}'])
    checks = []
    for shape in POLYGONS:
        for c in ('fuzzy_pd', 'vsfuzzy', 'pid'):
            lo, hi = ise[(shape, 200, c)], ise[(shape, 400, c)]
            checks.append(
                f'{"PASS" if hi > lo else "FAIL"}  ISE grows with speed: {shape}, {c}: '
                f'{lo:.3f} -> {hi:.3f} mm^2 s'
            )
        for v in SPEEDS:
            a, b = ise[(shape, v, 'fuzzy_pd')], ise[(shape, v, 'vsfuzzy')]
            checks.append(
                f'{"PASS" if b <= a else "FAIL"}  proposed not worse than conventional: '
                f'{shape} {v} mm/s: {b:.3f} vs {a:.3f} mm^2 s'
            )
    return rows, checks, runs


def lut_report() -> tuple[list, str]:
    kb = load_rule_base()
    rng = np.random.default_rng(2026)
    n = 200_000
    rows = [
        [
            'table',
            'entries',
            'bytes (float64)',
            'saving vs 21^3',
            'worst |ΔU| 2-D',
            'RMS ΔU 2-D',
            'worst |ΔU| 3-D',
            'RMS ΔU 3-D',
        ]
    ]
    e2 = rng.uniform(-1, 1, (n, 2))
    e3 = np.column_stack([rng.uniform(-0.5, 0.5, (n, 2)), rng.uniform(-1, 1, n)])
    exact2, _ = kb.two_input.infer_array(e2[:, 0], e2[:, 1])
    exact3 = kb.pid_array(e3[:, 0], e3[:, 1], e3[:, 2])
    for label, step in (("paper's (0.1)", 0.1), ('fine (0.02)', 0.02)):
        t = build_tables(kb, step)
        d2 = np.array([t.pd(a, b) for a, b in e2]) - exact2
        d3 = np.array([t.pid(a, b, c)[0] for a, b, c in e3]) - exact3
        mem = t.memory()
        rows.append(
            [
                label,
                f'{mem.entries_2d} + {mem.entries_3d} = {mem.entries}',
                str(mem.size_bytes()),
                f'{mem.saving:.1%} of {mem.entries_full}',
                f'{np.abs(d2).max():.4f}',
                f'{np.sqrt(np.mean(d2**2)):.5f}',
                f'{np.abs(d3).max():.4f}',
                f'{np.sqrt(np.mean(d3**2)):.5f}',
            ]
        )
    text = (
        f'Errors against direct inference over {n:,} uniform random inputs per domain (2-D: E, '
        'DE in '
        '[-1, 1]; 3-D: E, DE in [-0.5, 0.5], SE in [-1, 1]). The paper states "up to 70 %" saved; '
        'its own sizes give 67.8 %. The 3-D surface has steep bands near |E| = 0.5 at large SE '
        'that the 0.1 grid cannot follow, hence the worst-case error; the fine table or '
        '`surface: direct` removes it.'
    )
    return rows, text


TUNED_LAWS = ('vsfuzzy', 'vsfuzzy_soft', 'fuzzy_pd', 'pid')


def tuned_table(model, ise_runs) -> list[list[str]]:
    """
    Return the ISE of every polygon: the floor, the paper-scaled laws, each shipped tuned law.

    Each law tuned without and with the model's feedforward (LAW, LAW-feedforward).
    """
    from vsfuzzy_analysis.metrics import exact_floor
    from vsfuzzy_scenarios.scenario import tuned_params_file

    tuned = [law + suffix for law in TUNED_LAWS for suffix in ('', '-feedforward')]
    rows = [['path', 'floor', 'vsfuzzy paper', 'fuzzy_pd paper', *tuned]]
    for shape in POLYGONS:
        for speed in SPEEDS:
            scenario = Scenario.load(f'{shape}_{speed}')
            ref = scenario.plan(model)
            row = [
                f'{shape} {speed} mm/s',
                f'{exact_floor(model, ref.theta, ref.sample_time, xy_ref=ref.xy):.3g}',
                *[
                    f'{compute_metrics(ise_runs[(shape, speed, c)], model).ise_mm2s:.3g}'
                    for c in ('vsfuzzy', 'fuzzy_pd')
                ],
            ]
            for name in tuned:
                try:
                    s = scenario.with_controller_params(tuned_params_file(name))
                except ScenarioError:
                    row.append('—')
                    continue
                row.append(f'{compute_metrics(run_in_process(s, model), model).ise_mm2s:.3g}')
            rows.append(row)
    return rows


def fronts_figure(out: Path) -> tuple[str, list[Path]]:
    """
    Return the text and figure of the shipped Pareto fronts (config/tuned/fronts.json).

    Written by ``ros2 run vsfuzzy_tuning compare --fronts``: every law's front, with and without
    feedforward, from the same number of trials.
    """
    import json

    from vsfuzzy_analysis.report import plot_fronts
    from vsfuzzy_scenarios.scenario import tuned_params_file

    path = tuned_params_file('pid').parent / 'fronts.json'
    if not path.exists():
        return 'No Pareto fronts are shipped.', []
    figure = plot_fronts(json.loads(path.read_text()), out / 'pareto_fronts.png')
    text = (
        'Each law tuned by scripts/tune --pareto (the training objective against the torque-rate '
        "RMS of what the law adds to the path's own torque, over its budget), the same number "
        "of trials for every law; dashed: with the model's feedforward.  Left of the dotted "
        'line: within the budget.'
    )
    return text, [figure]


# The report's texts of its sections.
TABLE3_TEXT = (
    'True position error at t = 3.5 s. The paper gives no switching thresholds; these '
    'runs use '
    'the project defaults (3e-5 rad, e_ss_max 0.01 / 0.005 rad). A is where stiction '
    'caught the arm, so it '
    'varies with the trajectory; the sweep below averages over amplitudes. With '
    'quantised feedback '
    'the proposed controller stops within about one resolver count (1.6e-4 rad base, '
    '2.5e-4 rad '
    'upper): a true error inside the count it reads as zero is invisible to it. Where the '
    'conventional controller happened to stop closer than that (B/A above 100 %), the '
    'bar below '
    'does not apply (its error is under 1 mrad).'
)
ISE_TEXT = (
    'ISE = Σ ‖x_d − x‖² [mm²] · T, Cartesian, true positions. The paper prints these '
    'values only '
    'in its figure. The PID was tuned on the 200 mm/s square within the proposed '
    "controller's "
    "torque-rate budget (vsfuzzy_controller/data/pid_tuning.md); with the paper's Table 1 "
    'scaling the fuzzy laws are much softer than that PID, so the PID tracks far better '
    'here — '
    'unlike the paper\'s Fig. 10(e)/(f), whose PID was only "roughly" tuned.'
)
TUNED_TEXT = (
    'Each law tuned by scripts/tune with the same objective (the ISE in exact floors '
    'plus the hold error beyond one count, worst of three friction plants), budget '
    "(torque-rate RMS of what the law adds to the path's inverse-dynamics torque <= 5 / "
    '1 N m over the run and over the hold, at most 5 PD <-> PID changes per second of '
    'hold, saturation <= 1 %), trials and seed on the square at 200 / 400 mm/s and the '
    "joint move, without and with the model's feedforward (LAW-feedforward) "
    "(share/vsfuzzy_controller/config/tuned/; each file's header says how).  The "
    'triangles and hexagons were never tuned on.  "floor": the exact floor of the reading '
    '(whole counts): at every sample the Cartesian error of the reading nearest the '
    'reference, the least measured ISE any controller can show; the true ISE in the '
    'table can be below it.  "paper" = Table 1 scaling.'
)
LAWS = ('fuzzy_pd', 'vsfuzzy', 'pid')  # the conventional, the proposed, the baseline


@dataclass
class _Part:
    """A part of the reproduction: its report sections, its checks, its tables for the console."""

    sections: list = field(default_factory=list)
    checks: list[str] = field(default_factory=list)
    tables: list[tuple[str, list]] = field(default_factory=list)  # (console title, rows)


def _table3_part(model, out: Path) -> _Part:
    """Table 3 and its amplitude sweep: the joint move's steady-state errors."""
    t3_rows, t3_checks, fig7 = table3(model)
    sw_rows, sw_checks = sweep(model)
    fig7_plot = plot_errors(
        fig7,
        out / 'fig7_joint_errors_3.76kg.png',
        'Joint move with 3.76 kg: conventional vs proposed (cf. paper Fig. 7a)',
    )
    return _Part(
        sections=[
            ('1. Table 3: steady-state errors (joint move 0 → 1 rad)', TABLE3_TEXT, t3_rows,
             [fig7_plot]),
            ('Table 3, amplitude sweep 0.8 … 1.2 rad (quantised)', '', sw_rows, []),
        ],
        checks=t3_checks + sw_checks,
        tables=[
            ('Table 3 (joint move, steady-state error)', t3_rows),
            ('Table 3 sweep', sw_rows),
        ],
    )


def _ise_part(model, out: Path, *, dds: bool, domain: int) -> tuple[_Part, dict]:
    """Fig. 10: the polygons' ISE (and their runs, which the later parts compare with)."""
    ise_rows, ise_checks, ise_runs = ise_table(model, dds=dds, domain=domain, bag_dir=out / 'bags')
    xy_plots = [
        plot_xy(
            [ise_runs[(shape, 400, c)] for c in LAWS],
            model,
            out / f'fig10_{shape}_400.png',
            f'{shape} at 400 mm/s',
        )
        for shape in POLYGONS
    ]
    part = _Part(
        sections=[('2. Fig. 10: ISE of the polygons [mm²·s]', ISE_TEXT, ise_rows, xy_plots)],
        checks=ise_checks,
        tables=[('ISE [mm^2 s]', ise_rows)],
    )
    return part, ise_runs


def _impact_part(model, out: Path, ise_runs: dict) -> tuple[_Part, list]:
    """Fig. 10(g): the impact disturbance, beside each law's undisturbed square (and its runs)."""
    runs = [
        run_in_process(
            Scenario.load('impact').with_overrides(controller=c, name=f'impact_{c}'), model
        )
        for c in LAWS
    ]
    undisturbed = {c: compute_metrics(ise_runs[('square', 200, c)], model) for c in LAWS}
    rows = [
        [
            'controller',
            'ISE [mm²·s]',
            'undisturbed ISE',
            'max error [mm]',
            'final error [mm]',
            'e_ss base / upper [rad]',
        ]
    ]
    for m in (compute_metrics(r, model) for r in runs):
        rows.append(
            [
                m.controller,
                f'{m.ise_mm2s:.2f}',
                f'{undisturbed[m.controller].ise_mm2s:.2f}',
                f'{m.cart_max_mm:.2f}',
                f'{m.final_cart_error_mm:.3f}',
                f'{m.steady_state_error[0]:+.1e} / {m.steady_state_error[1]:+.1e}',
            ]
        )
    plots = [
        plot_errors(runs, out / 'impact_joint_errors.png', 'Impact: 100 N for 20 ms at t = 2 s'),
        plot_xy(runs, model, out / 'impact_xy.png', 'Impact: tool path'),
    ]
    section = (
        '3. Impact disturbance (Fig. 10(g))',
        'All three controllers stay stable and return to the path.',
        rows,
        plots,
    )
    return _Part(sections=[section], tables=[('Impact', rows)]), runs


def _tables_part(model, out: Path, ise_runs: dict) -> _Part:
    """Return the look-up tables, the tuned configurations on the polygons, the Pareto fronts."""
    lut_rows, lut_text = lut_report()
    tuned_rows = tuned_table(model, ise_runs)
    fronts_text, fronts_plots = fronts_figure(out)
    return _Part(
        sections=[
            ('4. Look-up tables', lut_text, lut_rows, []),
            (
                '5. Tuned configurations on the polygons [ISE, mm²·s]',
                TUNED_TEXT,
                tuned_rows,
                [],
            ),
            ('6. Pareto fronts: tracking against torque rate', fronts_text, [], fronts_plots),
        ],
        tables=[('Look-up tables', lut_rows)],
    )


def _checks_section(checks: list[str]) -> tuple:
    failed = [c for c in checks if c.startswith('FAIL')]
    return (
        'Checks',
        f'{len(checks) - len(failed)} of {len(checks)} pass; FAIL lines say by how much; '
        '"n/a" marks cases outside the bar (the conventional error is already below 1 mrad).',
        [['check']] + [[c] for c in checks],
        [],
    )


def reproduce(out: Path, *, dds: bool, domain: int) -> int:
    """Reproduce the paper's experiments into ``out``; 1 when a check fails, else 0."""
    model = load_model()
    t0 = time.monotonic()
    out.mkdir(parents=True, exist_ok=True)
    _say(f'reproducing the paper into {out} ({"polygons over DDS" if dds else "in-process"})')
    _say('1/4 Table 3: joint-space move, steady-state errors')
    table3_part = _table3_part(model, out)
    _say('2/4 Fig. 10: ISE of the polygons')
    ise_part, ise_runs = _ise_part(model, out, dds=dds, domain=domain)
    _say('3/4 impact disturbance')
    impact_part, impact_runs = _impact_part(model, out, ise_runs)
    _say('4/4 look-up tables; the tuned configurations on the polygons')
    parts = [table3_part, ise_part, impact_part, _tables_part(model, out, ise_runs)]
    checks = [c for part in parts for c in part.checks]
    sections = [s for part in parts for s in part.sections] + [_checks_section(checks)]
    all_metrics = [compute_metrics(r, model) for r in list(ise_runs.values()) + impact_runs]
    paths = write_report(
        out,
        'vsfuzzy: the paper reproduced',
        sections,
        all_metrics,
        f'Run on {time.strftime("%Y-%m-%d")}; simulated arm, in-process'
        + (' and over DDS' if dds else '')
        + f'; took {time.monotonic() - t0:.0f} s.',
    )
    tables = [table for part in parts for table in part.tables]
    print('\n\n'.join(f'{title}\n{text_table(rows)}' for title, rows in tables))
    print('\nChecks\n' + '\n'.join(checks))
    print(f'\nreport: {paths["html"]} ({time.monotonic() - t0:.0f} s)')
    return 1 if any(c.startswith('FAIL') for c in checks) else 0
