"""
Every console entry point of every package names a module and a function that exist.

Each package's setup.py is read with ``ast`` (never run); each ``name = module:function`` is
imported from the installed workspace and the function must be callable.  An entry made by
``vsfuzzy_ros.entry.node_entry`` runs another module's function later: that one is imported too.
"""

import ast
import importlib
from pathlib import Path

import pytest

WORKSPACE = Path(__file__).resolve().parents[2]


def console_scripts(setup_py: Path) -> list[str]:
    """Return the console_scripts lines of a setup.py ('name = module:function')."""
    for node in ast.walk(ast.parse(setup_py.read_text(), str(setup_py))):
        if isinstance(node, ast.keyword) and node.arg == 'entry_points':
            entry_points = ast.literal_eval(node.value)
            return list(entry_points.get('console_scripts', []))
    return []


ENTRIES = [
    (setup.parent.name, line)
    for setup in sorted(WORKSPACE.glob('*/setup.py'))
    for line in console_scripts(setup)
]


def test_the_packages_have_entry_points_to_check():
    names = {line.split('=')[0].strip() for _, line in ENTRIES}
    assert {'sim', 'hardware_bridge', 'device_emulator', 'cia402_emulator'} <= names, names


@pytest.mark.parametrize('package, line', ENTRIES, ids=[line.split('=')[0] for _, line in ENTRIES])
def test_an_entry_point_names_a_module_and_a_function_that_exist(package, line):
    name, _, target = (part.strip() for part in line.partition('='))
    module, _, function = target.partition(':')
    entry = getattr(importlib.import_module(module), function, None)
    assert callable(entry), f'{package}: {name} = {target}: no such function'
    inner = getattr(entry, 'target', None)  # a node_entry: the module it runs
    if inner is not None:
        run = getattr(importlib.import_module(inner[0]), inner[1], None)
        assert callable(run), f'{package}: {name} runs {inner[0]}.{inner[1]}: no such function'
