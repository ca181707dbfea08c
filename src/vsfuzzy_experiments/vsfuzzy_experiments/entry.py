"""
Console scripts of vsfuzzy_experiments: every executable of the experiments, in one place.

The executables are the packages' interface (``ros2 run vsfuzzy_experiments X``); the code they
run lives in the package of its concern (vsfuzzy_bag, vsfuzzy_live, vsfuzzy_analysis, this
package's cli).  Signals are handled before the imports (vsfuzzy_ros.entry): the nodes (record,
live_view) note a signal until their main loop takes it over; the runners (experiment, demo,
reproduce_paper) stop what they started and exit with 128 + the signal.
"""

from vsfuzzy_ros.entry import node_entry, runner_entry

__all__ = ['record', 'play', 'analyse', 'live_view', 'experiment', 'demo', 'reproduce_paper']

record = node_entry('vsfuzzy_bag.record')
live_view = node_entry('vsfuzzy_live.live_view')
experiment = runner_entry('vsfuzzy_experiments.cli', 'experiment_main')
demo = runner_entry('vsfuzzy_experiments.cli', 'demo_main')
reproduce_paper = runner_entry('vsfuzzy_experiments.cli', 'reproduce_main')


def play() -> int:
    """Run ``ros2 run vsfuzzy_experiments play BAG ...`` (vsfuzzy_bag.play)."""
    from vsfuzzy_bag.play import main

    return main()


def analyse() -> int:
    """Run ``ros2 run vsfuzzy_experiments analyse BAG ...`` (vsfuzzy_analysis.analyse_cli)."""
    from vsfuzzy_analysis.analyse_cli import main

    return main()
