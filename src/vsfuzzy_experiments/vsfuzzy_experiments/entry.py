"""
Console scripts of vsfuzzy_experiments: signals handled before the imports (vsfuzzy_ros.entry).

The nodes (record, live_view) note a signal until their main loop takes it over; the runners
(experiment, demo, reproduce_paper) stop what they started and exit with 128 + the signal.
"""

from vsfuzzy_ros.entry import node_entry, runner_entry

__all__ = ['record', 'live_view', 'experiment', 'demo', 'reproduce_paper']

record = node_entry('vsfuzzy_experiments.record')
live_view = node_entry('vsfuzzy_experiments.live_view')
experiment = runner_entry('vsfuzzy_experiments.cli', 'experiment_main')
demo = runner_entry('vsfuzzy_experiments.cli', 'demo_main')
reproduce_paper = runner_entry('vsfuzzy_experiments.cli', 'reproduce_main')
