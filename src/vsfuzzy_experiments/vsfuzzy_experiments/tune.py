"""Tune the PID baseline: Ziegler-Nichols start, then a coordinate search on the scenario's ISE.

    scripts/tune-pid [--scenario square_200] [--rounds 4]

The paper tuned its PID "roughly via Ziegler-Nichols tuning rules and then finely tuned" (§4).  Here
the start is :func:`vsfuzzy_controller.tuning.ziegler_nichols` on each joint linearised at the mean
elbow angle of the path; the search then multiplies one gain at a time by factors 2^(+-s), keeping a
change when the in-process ISE drops, with s halving each round.  The result is printed as the
``pid:`` block of the controller's YAML.

Constraint (why): on ISE alone the search drives the gains to ~3e4 N m/rad, where one resolver count
(1.6e-4 rad) is a 5 N m torque step — a drive would buzz, and the comparison would be between a
stiff, noisy PID and a soft fuzzy law.  So the tuned PID must stay within the proposed controller's
torque-rate budget: on each joint the RMS of the sample-to-sample torque change may not exceed that of
``vsfuzzy`` on the same scenario.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from scara_model import Payload, load_model
from vsfuzzy_controller.tuning import joint_inertia, ultimate_gain, ziegler_nichols

from .experiment import Scenario, run_in_process
from .metrics import compute_metrics


def zn_gains(model, scenario: Scenario) -> list[tuple[float, float, float]]:
    ref = scenario.plan(model)
    theta2 = float(ref.theta[:, 1].mean())
    payload = Payload(scenario.sim.get('payload_mass', 0.0), scenario.sim.get('payload_inertia', 0.0))
    inertia = joint_inertia(model, theta2, payload)
    return [ziegler_nichols(ultimate_gain(inertia[j], model.viscous_friction[j], model.sample_time))
            for j in (0, 1)]


def torque_rate_rms(run) -> list[float]:
    """RMS of the sample-to-sample torque change per joint [N m]."""
    d = np.diff(run.torque, axis=0)
    return np.sqrt(np.mean(d * d, axis=0)).tolist()


def evaluate(model, scenario: Scenario, gains, budget=None) -> float:
    """ISE of the PID with these gains; inf when unstable or over the torque-rate budget."""
    params = {'controller': 'pid', 'pid.kp': [g[0] for g in gains], 'pid.ki': [g[1] for g in gains],
              'pid.kd': [g[2] for g in gains]}
    s = Scenario(scenario.name, planner=scenario.planner, sim=scenario.sim,
                 controller={**scenario.controller, **params})
    run = run_in_process(s, model)
    if budget is not None and any(r > b for r, b in zip(torque_rate_rms(run), budget)):
        return math.inf
    ise = compute_metrics(run, model).ise_mm2s
    return ise if ise is not None and math.isfinite(ise) else math.inf


def tune(scenario_name: str, rounds: int, log=print):
    model = load_model()
    scenario = Scenario.load(scenario_name)
    start = zn_gains(model, scenario)
    gains = [list(g) for g in start]
    proposed = run_in_process(scenario.with_overrides(controller='vsfuzzy'), model)
    budget = torque_rate_rms(proposed)
    log(f"torque-rate budget (vsfuzzy on {scenario.name}): {budget[0]:.3f}, {budget[1]:.3f} N m RMS; "
        f"vsfuzzy ISE {compute_metrics(proposed, model).ise_mm2s:.2f} mm^2 s")
    best = evaluate(model, scenario, gains, budget)
    log(f'Ziegler-Nichols start: {format_gains(gains)}  ISE {best:.2f} mm^2 s')
    step = 3.0
    for r in range(rounds):
        improved = True
        while improved:
            improved = False
            for j in (0, 1):
                for g in range(3):
                    for sign in (1.0, -1.0):
                        trial = [list(x) for x in gains]
                        trial[j][g] *= 2.0 ** (sign * step)
                        ise = evaluate(model, scenario, trial, budget)
                        if ise < best * (1 - 1e-4):
                            gains, best, improved = trial, ise, True
        log(f'round {r + 1} (factor 2^{step:g}): {format_gains(gains)}  ISE {best:.3f} mm^2 s')
        step /= 2.0
    return start, gains, best


def format_gains(gains) -> str:
    return ', '.join(f'j{j}: kp {g[0]:.4g} ki {g[1]:.4g} kd {g[2]:.4g}' for j, g in enumerate(gains))


def main(args=None) -> int:
    parser = argparse.ArgumentParser(prog='tune-pid', description=__doc__.split('\n\n')[0])
    parser.add_argument('--scenario', default='square_200')
    parser.add_argument('--rounds', type=int, default=4)
    options = parser.parse_args(sys.argv[1:] if args is None else args)
    t0 = time.monotonic()
    start, gains, best = tune(options.scenario, options.rounds)
    print(f'\ndone in {time.monotonic() - t0:.1f} s; for vsfuzzy_controller/data/controller.yaml:')
    print('    pid:')
    for i, key in enumerate(('kp', 'ki', 'kd')):
        print(f'      {key}: [{gains[0][i]:.6g}, {gains[1][i]:.6g}]')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
