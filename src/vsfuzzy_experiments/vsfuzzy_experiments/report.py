"""
Plots (PNG), comparison tables, and reports (Markdown, self-contained HTML, CSV, JSON).

Plots compare several runs of one scenario overlaid:
* joint errors over time in mrad, with the PID mode of the variable-structure runs shaded;
* XY desired vs actual, with a zoom on the corner of largest error;
* commanded torque with the motor limits.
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

__all__ = ['plot_errors', 'plot_xy', 'plot_torque', 'metrics_table', 'write_report']

COLOURS = {'vsfuzzy': '#1b7837', 'fuzzy_pd': '#c2185b', 'pid': '#1f5fa8'}
LABELS = {
    'vsfuzzy': 'proposed (variable-structure fuzzy)',
    'fuzzy_pd': 'conventional fuzzy PD',
    'pid': 'PID',
}


def _colour(run: Run, i: int) -> str:
    return COLOURS.get(run.controller, f'C{i}')


def _label(run: Run) -> str:
    return f'{run.name} — {LABELS.get(run.controller, run.controller or "?")}'


def _theta(run: Run) -> np.ndarray:
    return run.theta_true if run.theta_true is not None else run.theta_meas


def plot_errors(runs: Sequence[Run], path: Path, title: str = '') -> Path:
    fig, axes = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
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
    handles, labels = axes[0].get_legend_handles_labels()
    uniq = dict(zip(labels, handles))
    axes[0].legend(uniq.values(), uniq.keys(), fontsize=8, loc='upper right')
    axes[-1].set_xlabel('time [s]')
    fig.suptitle(title or 'Joint position errors (true position)')
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
    return path


def plot_xy(runs: Sequence[Run], model: ScaraModel, path: Path, title: str = '') -> Path | None:
    runs = [r for r in runs if r.xy_ref is not None]
    if not runs:
        return None
    fig, (ax, zoom) = plt.subplots(1, 2, figsize=(11, 5.2))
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
        corners = corner_indices(run.xy_ref)
        for k in corners:
            a, b = max(0, k - 10), k + 11
            if err[a:b].max() > worst:
                worst, worst_k = err[a:b].max(), k
    cx, cy = ref[worst_k]
    half = max(3.0 * worst * 1e3, 0.5)
    zoom.set_xlim(cx - half, cx + half)
    zoom.set_ylim(cy - half, cy + half)
    zoom.set_title(f'corner at ({cx:.0f}, {cy:.0f}) mm, ±{half:.2f} mm', fontsize=10)
    ax.set_title('tool path', fontsize=10)
    for a in (ax, zoom):
        a.set_aspect('equal', adjustable='box')
        a.set_xlabel('x [mm]')
        a.set_ylabel('y [mm]')
        a.grid(alpha=0.3)
    ax.legend(fontsize=7, loc='lower left')
    fig.suptitle(title or 'Desired and actual tool path')
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
    return path


def plot_torque(
    runs: Sequence[Run], model: ScaraModel, path: Path, title: str = ''
) -> Path | None:
    runs = [r for r in runs if r.torque is not None]
    if not runs:
        return None
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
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
    axes[0].legend(fontsize=8, loc='upper right')
    axes[-1].set_xlabel('time [s]')
    fig.suptitle(title or 'Commanded torque')
    fig.tight_layout()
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
    return rows


def markdown_table(rows: list[list[str]]) -> str:
    out = ['| ' + ' | '.join(rows[0]) + ' |', '|' + '---|' * len(rows[0])]
    out += ['| ' + ' | '.join(r) + ' |' for r in rows[1:]]
    return '\n'.join(out)


def text_table(rows: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ['  '.join(c.ljust(w) for c, w in zip(r, widths)) for r in rows]
    lines.insert(1, '  '.join('-' * w for w in widths))
    return '\n'.join(lines)


def _html_table(rows: list[list[str]]) -> str:
    head = ''.join(f'<th>{html.escape(c)}</th>' for c in rows[0])
    body = ''.join(
        '<tr>' + ''.join(f'<td>{html.escape(c)}</td>' for c in r) + '</tr>' for r in rows[1:]
    )
    return f'<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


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
