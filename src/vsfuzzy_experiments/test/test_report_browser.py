"""
The HTML report opened in a real browser: headless Chromium (Debian's), driven by puppeteer-core.

No console or page errors, no request but the file itself and its embedded data: URLs (it opens
from a file, with no server and no internet), every image loaded, and the comparison table holds
the numbers of the run's metrics.json.
"""

import json
from pathlib import Path
import shutil
import subprocess

from scara_model import load_model
from vsfuzzy_experiments.cli import compare
from vsfuzzy_scenarios.in_process import run_in_process
from vsfuzzy_scenarios.scenario import Scenario

JS = Path(__file__).resolve().parent / 'js'


def test_report_opens_in_chromium_with_every_image_and_the_runs_numbers(tmp_path):
    chromium = shutil.which('chromium') or shutil.which('chromium-browser')
    assert chromium, "Chromium is needed (scripts/setup installs Debian's 'chromium' as root)"
    node = shutil.which('node')
    assert node and (JS / 'node_modules' / 'puppeteer-core').exists(), 'run scripts/setup'
    model = load_model()
    runs = []
    for law in ('fuzzy_pd', 'vsfuzzy', 'pid'):
        scenario = Scenario.load('square_200').with_overrides(controller=law)
        scenario.name = f'square_200_{law}'
        runs.append(run_in_process(scenario, model))
    out = tmp_path / 'report'
    compare(runs, model, out, 'square 200 mm/s')
    seen = subprocess.run(
        [node, str(JS / 'open_report.mjs'), chromium, str(out / 'report.html')],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert seen.returncode == 0, seen.stderr[-2000:]
    page = json.loads(seen.stdout)
    assert page['title'] == 'square 200 mm/s'
    assert page['console_errors'] == [] and page['page_errors'] == [] and page['failed'] == []
    assert all(url.startswith(('file:', 'data:')) for url in page['requests']), page['requests']
    assert len(page['images']) == 3, page['images']
    for img in page['images']:
        assert img['complete'] and img['width'] >= 400 and img['height'] >= 200, img

    # The comparison table holds the numbers of metrics.json, as printed (ISE to 4 digits).
    metrics = {m['name']: m for m in json.loads((out / 'metrics.json').read_text())}
    table = page['tables'][0]
    header, rows = table[0], {row[0]: row for row in table[1:]}
    assert sorted(rows) == sorted(metrics)
    for name, m in metrics.items():
        row = dict(zip(header, rows[name]))
        assert row['controller'] == m['controller']
        assert abs(float(row['ISE [mm²·s]']) - m['ise_mm2s']) <= 5e-4 * abs(m['ise_mm2s'])
        assert abs(float(row['max [mm]']) - m['cart_max_mm']) <= 0.05
        assert float(row['e_ss base [rad]']) == float(f'{m["steady_state_error"][0]:+.2e}')
        assert float(row['e_ss upper [rad]']) == float(f'{m["steady_state_error"][1]:+.2e}')
