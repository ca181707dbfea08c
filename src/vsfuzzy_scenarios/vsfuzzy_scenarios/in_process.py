"""
A scenario run in-process: the plant, the planner's trajectory and the controller in one loop.

What the DDS graph computes, without DDS or processes (vsfuzzy_bringup runs the same scenario as
separate nodes); the :class:`~vsfuzzy_analysis.runs.Run` it returns has the arrays a run's bag
gives, so the two can be compared exactly.  Pure: no ROS graph, no process.
"""

from __future__ import annotations

import numpy as np
from path_planner.trajectory import IntervalCache
from scara_model import ScaraModel
from scara_sim.settings import build_plant
from vsfuzzy_analysis.runs import describe_from_scenario, Run
from vsfuzzy_controller.settings import build_controller

from .scenario import Scenario

__all__ = ['run_in_process']


def run_in_process(scenario: Scenario, model: ScaraModel, *, surface=None) -> Run:
    """
    Return the scenario with the three cores in one loop.

    What the DDS graph computes, without DDS: each reading passes the controller's reading stage
    (resolver semantics, observer) before the law; with ``feedforward.mode: model`` the law also
    gets each sample's desired acceleration, or with ``feedforward.interval: mean`` its hold
    interval's quadrature nodes, as the controller node gets them from the planner; with
    ``identification.mode`` the law identifies as the node does, and ``Run.estimates`` holds the
    estimates after each sample.
    """
    from vsfuzzy_controller.feedforward import WithFeedforward
    from vsfuzzy_controller.settings import build_reading

    ref = scenario.plan(model)
    plant = build_plant(scenario.sim_parameters(ref), model)
    law = build_controller(scenario.controller, model, surface=surface)
    reading = build_reading(scenario.controller, model)
    feedforward = isinstance(law, WithFeedforward)
    alpha = ref.alpha if feedforward else None
    mean = feedforward and law.feedforward.interval == 'mean'
    intervals = IntervalCache(ref) if mean else None  # the planner node's very computation
    n = ref.samples
    meas = np.empty((n, 2))
    view = np.empty((n, 2))  # the law's own view of the position: theta_d - e
    true = np.empty((n, 2))
    torque = np.empty((n, 2))
    mode = np.empty((n, 2), dtype=np.int8)
    sat = np.empty((n, 2), dtype=bool)
    ident = getattr(law, 'identification', None) if alpha is not None else None
    estimates = None if ident is None else np.empty((n, ident.n))
    for k in range(n):
        pos, vel = plant.measure()
        meas[k] = pos
        true[k] = plant.theta
        theta_d, omega_d = tuple(map(float, ref.theta[k])), tuple(map(float, ref.omega[k]))
        est_pos, est_vel = reading.estimate(pos, vel)
        if intervals is not None:
            tau = law.step(est_pos, est_vel, theta_d, omega_d, None, interval=intervals.nodes(k))
        elif alpha is not None:
            tau = law.step(est_pos, est_vel, theta_d, omega_d, None, tuple(map(float, alpha[k])))
        else:
            tau = law.step(est_pos, est_vel, theta_d, omega_d)
        reading.commanded(tau)
        torque[k] = tau
        d0, d1 = law.diagnostics
        view[k] = (theta_d[0] - d0.error, theta_d[1] - d1.error)
        mode[k] = (d0.mode, d1.mode)
        sat[k] = (d0.saturated, d1.saturated)
        if estimates is not None:
            estimates[k] = ident.estimates
        plant.step(tau)
    run = Run(
        scenario.name,
        ref.t.copy(),
        ref.theta.copy(),
        ref.omega.copy(),
        meas,
        true,
        torque,
        mode,
        sat,
        ref.xy.copy(),
        estimates=None
        if estimates is None
        else {name: estimates[:, i].copy() for i, name in enumerate(ident.names)},
        controller=law.name,
        sample_time=ref.sample_time,
        source='in-process',
        theta_ctrl=view,
    )
    describe_from_scenario(run, {'planner': scenario.planner, 'sim': scenario.sim}, model, ref)
    return run
