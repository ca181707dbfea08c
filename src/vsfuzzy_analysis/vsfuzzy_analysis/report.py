"""
Plots (PNG), comparison tables, and reports (Markdown, self-contained HTML, CSV, JSON).

Plots compare several runs of one scenario overlaid:
* joint errors over time in mrad, with the PID mode of the variable-structure runs shaded;
* XY desired vs actual, with a zoom on the corner of largest error;
* commanded torque with the motor limits;
* the controller's model estimates over time beside the plant's truth (runs that identify).

Tables: the figures of each run (true and measured ISE beside the exact floor of the reading),
and each lap of a repeated path with the estimates at its end.
"""

from __future__ import annotations

import base64
import csv
import html
import io
import json
import math
import os
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scara_model import forward_kinematics, ScaraModel  # noqa: E402

from .metrics import cartesian_error, corner_indices, Metrics  # noqa: E402
from .runs import Run  # noqa: E402

__all__ = [
    'plot_demo',
    'plot_errors',
    'plot_xy',
    'plot_torque',
    'plot_fronts',
    'plot_estimates',
    'metrics_table',
    'lap_table',
    'run_sections',
    'write_report',
]

# One colour per run, the same run the same colour in every figure (by its place in the list):
# distinct hues, readable on white and by most colour-blind readers (Okabe-Ito, then Tol's).
PALETTE = (
    '#0072B2',  # blue
    '#D55E00',  # vermilion
    '#009E73',  # bluish green
    '#CC79A7',  # reddish purple
    '#E69F00',  # orange
    '#56B4E9',  # sky blue
    '#000000',  # black
    '#882255',  # wine
    '#999933',  # olive
)
LABELS = {
    'vsfuzzy': 'proposed (variable-structure fuzzy)',
    'fuzzy_pd': 'conventional fuzzy PD',
    'pid': 'PID',
}


def _colour(run: Run, i: int) -> str:
    return PALETTE[i % len(PALETTE)]


def _legend_below(fig, axes, ncols: int = 2) -> None:
    """One legend for the figure, outside the axes (below them): it never hides a curve."""
    handles, labels = [], []
    for ax in np.atleast_1d(axes):
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if handles:
        fig.legend(handles, labels, loc='outside lower center', ncols=ncols, fontsize=8)


def _label(run: Run) -> str:
    return f'{run.name} — {LABELS.get(run.controller, run.controller or "?")}'


def _theta(run: Run) -> np.ndarray:
    return run.theta_true if run.theta_true is not None else run.theta_meas


def _worst_corner(run: Run, err: np.ndarray, worst: float, worst_k: int) -> tuple[float, int]:
    """Return (error, index) of the worst corner so far, with this run's errors around its own."""
    for k in corner_indices(run.xy_ref):
        lo, hi = max(0, k - 10), k + 11
        if err[lo:hi].max() > worst:
            worst, worst_k = float(err[lo:hi].max()), k
    return worst, worst_k


def _path_axes(path_ax, zoom, corner, half: float, label: str) -> None:
    """Zoom on ``corner`` [mm] by +-``half`` mm; both axes equal-scaled, labelled in mm."""
    cx, cy = corner
    zoom.set_xlim(cx - half, cx + half)
    zoom.set_ylim(cy - half, cy + half)
    zoom.set_title(f'{label} ({cx:.0f}, {cy:.0f}) mm, ±{half:.2g} mm', fontsize=9)
    for a in (path_ax, zoom):
        a.set_aspect('equal', adjustable='box')
        a.set_xlabel('x [mm]')
        a.set_ylabel('y [mm]')
        a.grid(alpha=0.3)


def plot_errors(runs: Sequence[Run], path: Path, title: str = '') -> Path:
    fig, axes = plt.subplots(2, 1, figsize=(10, 7.5), sharex=True, layout='constrained')
    for j, ax in enumerate(axes):
        for i, run in enumerate(runs):
            e = (run.theta_ref[:, j] - _theta(run)[:, j]) * 1e3
            ax.plot(run.t, e, color=_colour(run, i), lw=1.0, label=_label(run))
            if run.mode is not None and run.controller == 'vsfuzzy':
                pid = run.mode[:, j] == 1
                ax.fill_between(
                    run.t,
                    0,
                    1,
                    where=pid,
                    transform=ax.get_xaxis_transform(),
                    color=_colour(run, i),
                    alpha=0.12,
                    lw=0,
                    label=f'{run.name}: PID mode (steady state)',
                )
        ax.axhline(0.0, color='0.5', lw=0.5)
        ax.set_ylabel(f'{"base" if j == 0 else "upper"} joint error [mrad]')
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel('time [s]')
    fig.suptitle(title or 'Joint position errors (true position)')
    _legend_below(fig, axes)
    save_figure(fig, path)
    plt.close(fig)
    return path


def plot_xy(runs: Sequence[Run], model: ScaraModel, path: Path, title: str = '') -> Path | None:
    runs = [r for r in runs if r.xy_ref is not None]
    if not runs:
        return None
    fig, (ax, zoom) = plt.subplots(1, 2, figsize=(11, 6.2), layout='constrained')
    ref = runs[0].xy_ref * 1e3
    for a in (ax, zoom):
        a.plot(ref[:, 0], ref[:, 1], color='0.2', lw=1.0, ls='--', label='desired')
    worst_k, worst = 0, -1.0
    for i, run in enumerate(runs):
        th = _theta(run)
        x, y = forward_kinematics(model, th[:, 0], th[:, 1])
        for a in (ax, zoom):
            a.plot(x * 1e3, y * 1e3, color=_colour(run, i), lw=1.1, label=_label(run))
        err = np.hypot(*cartesian_error(model, run.xy_ref, th).T)
        worst, worst_k = _worst_corner(run, err, worst, worst_k)
    _path_axes(ax, zoom, ref[worst_k], max(3.0 * worst * 1e3, 0.5), 'corner at')
    ax.set_title('tool path', fontsize=10)
    fig.suptitle(title or 'Desired and actual tool path')
    _legend_below(fig, [ax])
    save_figure(fig, path)
    plt.close(fig)
    return path


def plot_torque(
    runs: Sequence[Run], model: ScaraModel, path: Path, title: str = ''
) -> Path | None:
    runs = [r for r in runs if r.torque is not None]
    if not runs:
        return None
    fig, axes = plt.subplots(2, 1, figsize=(10, 7), sharex=True, layout='constrained')
    for j, ax in enumerate(axes):
        limit = model.torque_limits[j]
        for i, run in enumerate(runs):
            ax.plot(run.t, run.torque[:, j], color=_colour(run, i), lw=0.9, label=_label(run))
        for s in (-1, 1):
            ax.axhline(s * limit, color='k', ls=':', lw=1.0)
        peak = max(np.max(np.abs(r.torque[:, j])) for r in runs)
        ax.set_ylim(-1.15 * max(peak, 1e-3), 1.15 * max(peak, 1e-3))
        ax.set_ylabel(f'{"base" if j == 0 else "upper"} torque [N m]\n(limit ±{limit:g})')
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel('time [s]')
    fig.suptitle(title or 'Commanded torque')
    _legend_below(fig, axes)
    save_figure(fig, path)
    plt.close(fig)
    return path


def plot_demo(runs: Sequence[Run], model: ScaraModel, path: Path) -> Path:
    """Draw the README's picture: the tracked square, its worst corner, the error over time."""
    from .metrics import compute_metrics

    fig = plt.figure(figsize=(12, 5.6), layout='constrained')
    grid = fig.add_gridspec(2, 2, width_ratios=(1.0, 1.25))
    xy, zoom, err = fig.add_subplot(grid[:, 0]), fig.add_subplot(grid[0, 1]), None
    err = fig.add_subplot(grid[1, 1])
    ref = runs[0].xy_ref * 1e3
    worst_k, worst = 0, -1.0
    for a in (xy, zoom):
        a.plot(ref[:, 0], ref[:, 1], color='0.35', lw=1.2, ls='--', label='desired path')
    for i, run in enumerate(runs):
        th = _theta(run)
        x, y = forward_kinematics(model, th[:, 0], th[:, 1])
        e = np.hypot(*cartesian_error(model, run.xy_ref, th).T) * 1e3
        ise = compute_metrics(run, model).ise_mm2s
        label = f'{run.name}: ISE {ise:.3g} mm²·s'
        for a in (xy, zoom):
            a.plot(x * 1e3, y * 1e3, color=_colour(run, i), lw=1.2, label=label)
        err.semilogy(run.t, np.maximum(e, 1e-4), color=_colour(run, i), lw=0.9)
        worst, worst_k = _worst_corner(run, e, worst, worst_k)
    _path_axes(xy, zoom, ref[worst_k], max(1.5 * worst, 0.5), 'the worst corner,')
    xy.set_title('tool path, 200 mm/s square', fontsize=10)
    err.set_xlabel('time [s]')
    err.set_ylabel('tracking error [mm]')
    err.grid(alpha=0.3, which='both')
    fig.suptitle('vsfuzzy demo: the square, paper-scaled and tuned laws (simulated arm)')
    _legend_below(fig, [xy], ncols=3)
    save_figure(fig, path)
    plt.close(fig)
    return path


def _fmt(v, digits=3) -> str:
    if v is None:
        return '—'
    if isinstance(v, float):
        if math.isnan(v):
            return 'never'
        return f'{v:.{digits}g}'
    return str(v)


def metrics_table(metrics: Sequence[Metrics]) -> list[list[str]]:
    """Rows (header first) comparing runs: the figures a person compares first."""
    rows = [
        [
            'run',
            'controller',
            'ISE [mm²·s]',
            'exact floor',
            'ISE / floor',
            'measured ISE',
            'its floor',
            'RMS [mm]',
            'max [mm]',
            'worst corner [mm]',
            'final [mm]',
            'e_ss base [rad]',
            'e_ss upper [rad]',
            'settling [s]',
            'PD→PID switches',
        ]
    ]
    for m in metrics:
        rows.append(
            [
                m.name,
                m.controller,
                _fmt(m.ise_mm2s, 4),
                _fmt(m.floor_mm2s, 3),
                _ratio(m.ise_mm2s, m.floor_mm2s),
                _fmt(m.ise_measured_mm2s, 4),
                _fmt(m.measured_floor_mm2s, 3),
                _fmt(m.cart_rms_mm),
                _fmt(m.cart_max_mm),
                _fmt(max(m.corner_errors_mm) if m.corner_errors_mm else None),
                _fmt(m.final_cart_error_mm),
                f'{m.steady_state_error[0]:+.2e}',
                f'{m.steady_state_error[1]:+.2e}',
                _fmt(m.settling_time),
                '/'.join(str(s) for s in m.switches) if m.switches else '—',
            ]
        )
    return mark_best(rows)


def _ratio(ise: float | None, floor: float | None) -> str:
    if ise is None or not floor:
        return '—'
    return f'{ise / floor:.3g}'


GRID_NAMES = {0.0: 'whole counts', 0.5: 'middle of the count', None: 'no grid'}


def floor_text(metrics: Sequence[Metrics]) -> str:
    """Say what the ISE columns are and on which grid each run's floor is."""
    grids = sorted(
        f'{m.name}: {GRID_NAMES.get(m.floor_grid, m.floor_grid)} ({m.measured_from})'
        for m in metrics
        if m.floor_mm2s is not None
    )
    return (
        'ISE from the true position where the run has it (true_joint_states), else the measured '
        'one.  Exact floor: at every sample the Cartesian error of the reading nearest the '
        "reference, on the resolver's whole counts: the scale of the true ISE, which can be "
        'below it.  Measured ISE: from the position the controller used (its own view in '
        'controller_state, else joint_states); its floor, on the grid of that reading, bounds '
        'it (no controller can show less).  '
        + ('Reading grids: ' + '; '.join(grids) + '.' if grids else '')
    )


def lap_table(metrics: Sequence[Metrics]) -> list[list[str]]:
    """Return rows (header first): each lap of each run with more than one, or with estimates."""
    rows = [
        [
            'run',
            'lap',
            'from [s]',
            'to [s]',
            'true ISE [mm²·s]',
            'exact floor',
            'true / floor',
            'measured ISE',
            'its floor',
            'estimates at the end',
        ]
    ]
    for m in metrics:
        if len(m.laps) < 2 and not any(lap.estimates for lap in m.laps):
            continue
        for lap in m.laps:
            rows.append(
                [
                    m.name,
                    str(lap.lap),
                    f'{lap.start:.3f}',
                    f'{lap.end:.3f}',
                    _fmt(lap.ise_true_mm2s, 4),
                    _fmt(lap.floor_mm2s, 3),
                    _ratio(lap.ise_true_mm2s, lap.floor_mm2s),
                    _fmt(lap.ise_measured_mm2s, 4),
                    _fmt(lap.measured_floor_mm2s, 3),
                    ', '.join(f'{k} {v:.4g}' for k, v in lap.estimates.items()) or '—',
                ]
            )
    return rows if len(rows) > 1 else []


# Units of the estimated parameters (vsfuzzy_msgs/ModelEstimates), by name without the joint.
ESTIMATE_UNITS = {
    'payload_mass': 'kg',
    'payload_inertia': 'kg·m²',
    'coulomb': 'N·m',
    'viscous': 'N·m·s/rad',
}


def plot_estimates(runs: Sequence[Run], path: Path, title: str = '') -> Path | None:
    """
    Draw each estimated parameter over time, one axis each, beside its truth where known.

    Truth (the run's ``truth``: the scenario's payload, the plant's friction) dashed, the model's
    nominal value dotted, lap starts as vertical lines.  None when no run has estimates.
    """
    if not any(r.estimates for r in runs):
        return None
    names = []
    for r in runs:
        names += [n for n in r.estimates if n not in names]
    fig, axes = plt.subplots(
        len(names), 1, figsize=(10, 2.2 * len(names) + 1), sharex=True, layout='constrained'
    )
    for ax, name in zip(np.atleast_1d(axes), names):
        for i, run in enumerate(runs):  # a run's colour is its place in the list, as elsewhere
            if not run.estimates:
                continue
            colour = _colour(run, i)
            if name in run.estimates:
                t, v = run.estimates_t, run.estimates[name]
                ax.plot(t, v, color=colour, lw=1.0, label=f'{run.name}: estimate')
            if name in run.truth:
                truth = run.truth[name]
                ax.axhline(truth, color=colour, ls='--', lw=0.9, label=f'{run.name}: truth')
            if name in run.estimates_nominal:
                nominal = run.estimates_nominal[name]
                ax.axhline(nominal, color='0.5', ls=':', lw=0.9, label='the model (nominal)')
            for k in (run.laps if run.laps is not None else [])[1:]:
                ax.axvline(run.t[k], color=colour, lw=0.5, alpha=0.5)
        unit = ESTIMATE_UNITS.get(name) or ESTIMATE_UNITS.get(name.rsplit('_', 1)[0], 'SI')
        ax.set_ylabel(f'{name} [{unit}]', fontsize=9)
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[-1].set_xlabel('time [s]')
    fig.suptitle(title or 'Model estimates (vertical lines: lap starts)')
    _legend_below(fig, axes, ncols=3)
    save_figure(fig, path)
    plt.close(fig)
    return path


def run_sections(
    runs: Sequence[Run],
    metrics: Sequence[Metrics],
    model: ScaraModel,
    out_dir: Path,
    title: str,
) -> list[tuple[str, str, list[list[str]], list[Path]]]:
    """Return the report's sections of compared runs: the table and plots, laps, estimates."""
    table = metrics_table(metrics)
    plots = [
        plot_errors(runs, out_dir / 'joint_errors.png', title),
        plot_xy(runs, model, out_dir / 'xy.png', title),
        plot_torque(runs, model, out_dir / 'torque.png', title),
    ]
    sections = [('Comparison', floor_text(metrics), table, [p for p in plots if p is not None])]
    laps = lap_table(metrics)
    estimates = plot_estimates(runs, out_dir / 'estimates.png', title)
    if laps or estimates:
        sections.append(
            (
                'Laps and model estimates',
                'Each lap of a repeated path (from the planner: the sample the arm is due back '
                'at the first vertex), the estimates at its end (the last published).',
                laps,
                [estimates] if estimates else [],
            )
        )
    return sections


BEST = '**'  # wraps the best value of a column (lowest magnitude), rendered per format


def _number(cell: str) -> float | None:
    try:
        return abs(float(cell))
    except ValueError:
        return None


def mark_best(rows: list[list[str]], first: int = 2) -> list[list[str]]:
    """Mark the best (smallest in magnitude) value of each numeric column, with 2+ runs."""
    if len(rows) < 3:
        return rows
    out = [list(r) for r in rows]
    for c in range(first, len(rows[0])):
        values = [_number(r[c]) for r in rows[1:]]
        if any(v is None for v in values) or len(set(values)) < 2:
            continue
        best = min(values)
        for r, v in zip(out[1:], values):
            if v == best:
                r[c] = f'{BEST}{r[c]}{BEST}'
    return out


def markdown_table(rows: list[list[str]]) -> str:
    out = ['| ' + ' | '.join(rows[0]) + ' |', '|' + '---|' * len(rows[0])]
    out += ['| ' + ' | '.join(r) + ' |' for r in rows[1:]]
    return '\n'.join(out)


def _plain(cell: str) -> str:
    return f'{cell[2:-2]}*' if cell.startswith(BEST) and cell.endswith(BEST) else cell


def text_table(rows: list[list[str]]) -> str:
    """Return the rows as aligned text; the best value of a column ends with '*'."""
    rows = [[_plain(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ['  '.join(c.ljust(w) for c, w in zip(r, widths)) for r in rows]
    lines.insert(1, '  '.join('-' * w for w in widths))
    return '\n'.join(lines)


def _html_table(rows: list[list[str]]) -> str:
    head = ''.join(f'<th>{html.escape(c)}</th>' for c in rows[0])

    def cell(c: str) -> str:
        if c.startswith(BEST) and c.endswith(BEST):
            return f'<td class="best" title="best of the column">{html.escape(c[2:-2])}</td>'
        return f'<td>{html.escape(c)}</td>'

    body = ''.join('<tr>' + ''.join(cell(c) for c in r) + '</tr>' for r in rows[1:])
    return f'<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def plot_fronts(fronts, path: Path, title: str = '') -> Path:
    """
    Draw Pareto fronts, {label: [(torque-rate ratio, objective)]}, on one figure; return ``path``.

    Dashed: with the model's feedforward; the dotted line is the budget.
    """
    fig, ax = plt.subplots(figsize=(8, 5))
    for i, (key, front) in enumerate(sorted(fronts.items())):
        if not front:
            continue
        x, y = zip(*sorted(front))
        ax.step(
            x,
            y,
            where='post',
            marker='o',
            ms=3,
            c=f'C{i % 10}',
            ls='--' if 'feedforward' in key else '-',
            label=key,
        )
    ax.axvline(1.0, c='#888', ls=':', label='the budget')
    ax.set_xscale('log')
    ax.set_yscale('log')
    ax.set_xlabel('torque-rate RMS of tau - tau_path, worst joint / its budget')
    ax.set_ylabel('objective (sum of ISE / exact floor + hold counts)')
    if title:
        ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_report(
    out_dir: Path,
    title: str,
    sections: Sequence[tuple[str, str, list[list[str]], Sequence[Path]]],
    metrics: Sequence[Metrics],
    intro: str = '',
) -> dict[str, Path]:
    """
    Write report.md, report.html (plots embedded), metrics.csv and metrics.json into ``out_dir``.

    ``sections``: (heading, text, table rows, plot paths) each.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    md = [f'# {title}', '', intro, '']
    body = [f'<h1>{html.escape(title)}</h1>', f'<p>{html.escape(intro)}</p>' if intro else '']
    for heading, text, rows, plots in sections:
        md += [f'## {heading}', '', text, '']
        body += [f'<h2>{html.escape(heading)}</h2>', f'<p>{html.escape(text)}</p>' if text else '']
        if rows:
            md += [markdown_table(rows), '']
            body.append(_html_table(rows))
        for p in plots:
            if p is None:
                continue
            md += [f'![{p.stem}]({p.name})', '']
            data = base64.b64encode(Path(p).read_bytes()).decode()
            body.append(
                f'<figure><img alt="{html.escape(p.stem)}" src="data:image/png;base64,{data}">'
                f'<figcaption>{html.escape(p.stem)}</figcaption></figure>'
            )
    style = (
        'body{font-family:system-ui,sans-serif;max-width:1150px;margin:2em auto;color:#222}'
        'table{border-collapse:collapse;margin:1em 0;font-size:13px}td,th{border:1px solid #ccc;'
        'padding:3px 8px;text-align:right}th{background:#f3f3f3}td:first-child,th:first-child'
        '{text-align:left}img{max-width:100%}figcaption{color:#666;font-size:12px}'
        'td.best{font-weight:bold;background:#e6f4ea}'
    )
    paths = {
        'md': out_dir / 'report.md',
        'html': out_dir / 'report.html',
        'csv': out_dir / 'metrics.csv',
        'json': out_dir / 'metrics.json',
    }
    write_atomic(paths['md'], '\n'.join(md))
    write_atomic(
        paths['html'],
        f'<!doctype html><html><head><meta charset="utf-8"><title>{html.escape(title)}'
        f'</title><style>{style}</style></head><body>{"".join(body)}</body></html>',
    )
    dicts = [m.as_dict() for m in metrics]
    write_atomic(paths['json'], json.dumps(dicts, indent=2))
    table = io.StringIO(newline='')
    if dicts:
        flat = [
            {k: (json.dumps(v) if isinstance(v, list) else v) for k, v in d.items()} for d in dicts
        ]
        writer = csv.DictWriter(table, fieldnames=list(flat[0]))
        writer.writeheader()
        writer.writerows(flat)
    write_atomic(paths['csv'], table.getvalue())
    return paths


def write_atomic(path: Path, data: str | bytes) -> None:
    """
    Write a file whole or not at all (a full disk leaves no cut report behind).

    An OSError names ``path``.
    """
    tmp = path.with_name(f'.{path.name}.partial')
    try:
        if isinstance(data, str):
            tmp.write_text(data)
        else:
            tmp.write_bytes(data)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OSError(exc.errno, exc.strerror, str(path)) from None


def save_figure(fig, path: Path) -> None:
    """``fig.savefig`` through :func:`write_atomic`."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format='png', dpi=110)
    write_atomic(path, buffer.getvalue())
