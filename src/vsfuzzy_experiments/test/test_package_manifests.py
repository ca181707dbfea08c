"""
Every package.xml declares what its package imports, and nothing it does not.

The imports of each package of the workspace (its modules; its tests separately) are read with
``ast`` (with interface types named as 'pkg/msg/Type', which are imported at run time) and mapped
to rosdep keys; they must equal the package's ``exec_depend`` / ``depend``
(modules) and ``test_depend`` (what only the tests import).  The same walk checks the layering:
no package imports a package above it, tests included, and the pure cores import no rclpy.
"""

import ast
from pathlib import Path
import re
import sys
import xml.etree.ElementTree as ET

import pytest

WORKSPACE = Path(__file__).resolve().parents[2]

# Import name -> rosdep key.  ROS packages (and the workspace's own) are their own key.  The
# python3-<name> keys are rosdistro's (rosdep/python.yaml, looked up there); libraries on PyPI only
# have python3-<name>-pip keys, which rosdistro lacks and the repository's rosdep/vsfuzzy.yaml
# defines (checked below).
KEYS = {
    'numpy': 'python3-numpy',
    'yaml': 'python3-yaml',
    'scipy': 'python3-scipy',
    'matplotlib': 'python3-matplotlib',
    'serial': 'python3-serial',
    'pytest': 'python3-pytest',
    'hypothesis': 'python3-hypothesis',
    'optuna': 'python3-optuna-pip',
    'mcap': 'python3-mcap-pip',
    'mcap_ros2': 'python3-mcap-ros2-support-pip',
    'rosbags': 'python3-rosbags-pip',
    'pinocchio': 'pinocchio',
    'foxglove': 'python3-foxglove-sdk-pip',
    'sqlalchemy': 'python3-sqlalchemy',
    'canopen': 'python3-canopen-pip',
    'can': 'python3-can-pip',
    'lz4': 'python3-lz4',
    'zstandard': 'python3-zstandard',
}
ROS = {
    'rclpy',
    'rcl_interfaces',
    'builtin_interfaces',
    'std_msgs',
    'std_srvs',
    'sensor_msgs',
    'geometry_msgs',
    'nav_msgs',
    'diagnostic_msgs',
    'rosgraph_msgs',
    'ament_index_python',
    'ament_flake8',
    'ament_pep257',
}
# Imported only by scripts/bench for its cross-check, installed by it from requirements/bench.txt.
OPTIONAL = {'skfuzzy', 'simpful'}
# The order of the layers: a package may import only packages of a lower layer.
LAYERS = {
    'vsfuzzy_params': 0,
    'scara_model': 1,
    'vsfuzzy_inference': 1,
    'vsfuzzy_msgs': 1,
    'vsfuzzy_ros': 1,
    'path_planner': 2,
    'scara_hardware': 2,
    'vsfuzzy_controller': 2,
    'vsfuzzy_bag': 2,
    'scara_sim': 3,
    'scara_board_link': 3,
    'scara_cia402': 3,
    'vsfuzzy_live': 3,
    'scara_fake_hardware': 4,
    'vsfuzzy_analysis': 4,
    'vsfuzzy_scenarios': 5,
    'vsfuzzy_bringup': 6,
    'vsfuzzy_experiments': 7,
    'vsfuzzy_tuning': 8,
}
# Modules that decide, compute or validate: no rclpy, no package that needs it.
PURE = [
    'scara_model/scara_model',
    'vsfuzzy_params/vsfuzzy_params',
    'vsfuzzy_inference/vsfuzzy_inference',
    'path_planner/path_planner/trajectory.py',
    'path_planner/path_planner/settings.py',
    'scara_sim/scara_sim/plant.py',
    'scara_sim/scara_sim/settings.py',
    'scara_sim/scara_sim/lockstep.py',
    'scara_hardware/scara_hardware/safety.py',
    'scara_hardware/scara_hardware/watchdog.py',
    'scara_hardware/scara_hardware/drive.py',
    'scara_hardware/scara_hardware/interface.py',
    'scara_hardware/scara_hardware/backends.py',
    'scara_hardware/scara_hardware/bridge_settings.py',
    'scara_board_link/scara_board_link/protocol.py',
    'scara_board_link/scara_board_link/transport.py',
    'scara_board_link/scara_board_link/client.py',
    'scara_board_link/scara_board_link/keys.py',
    'scara_board_link/scara_board_link/counters.py',
    'scara_board_link/scara_board_link/backend.py',
    'scara_cia402/scara_cia402/drive_profile.py',
    'scara_cia402/scara_cia402/strict_drive.py',
    'scara_cia402/scara_cia402/commander.py',
    'scara_cia402/scara_cia402/bus.py',
    'vsfuzzy_controller/vsfuzzy_controller/controllers.py',
    'vsfuzzy_controller/vsfuzzy_controller/pairing.py',
    'vsfuzzy_controller/vsfuzzy_controller/settings.py',
    'vsfuzzy_tuning/vsfuzzy_tuning/ziegler_nichols.py',
    'vsfuzzy_analysis/vsfuzzy_analysis/metrics.py',
    'vsfuzzy_analysis/vsfuzzy_analysis/report.py',
    'vsfuzzy_analysis/vsfuzzy_analysis/analyse_cli.py',
    'vsfuzzy_scenarios/vsfuzzy_scenarios',
]
NEEDS_RCLPY = {'rclpy', 'vsfuzzy_ros', 'vsfuzzy_msgs', 'rcl_interfaces'}
# vsfuzzy_ros.entry's wrappers: node_entry('pkg.module') imports pkg.module when it runs.
ENTRY_WRAPPERS = {'node_entry', 'runner_entry'}

INTERFACE = re.compile(r'^([a-z_]+)/(msg|srv)/[A-Z]\w*$')
PACKAGES = sorted(p.parent.name for p in WORKSPACE.glob('*/package.xml'))


def imports(files) -> set[str]:
    names = set()
    for f in files:
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, ast.Import):
                names |= {a.name.split('.')[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names.add(node.module.split('.')[0])
            elif (
                isinstance(node, ast.Call)
                and getattr(node.func, 'id', None) in ENTRY_WRAPPERS
                and node.args
                and isinstance(node.args[0], ast.Constant)
            ):
                # A console entry that imports its module once the signals are handled.
                names.add(node.args[0].value.split('.')[0])
            elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                # A type named as 'pkg/msg/Type' is imported at run time (the recorder does).
                match = INTERFACE.match(node.value)
                if match:
                    names.add(match.group(1))
    return {n for n in names if n not in sys.stdlib_module_names}


def python_files(package: str, tests: bool) -> list[Path]:
    root = WORKSPACE / package
    return [
        f
        for f in root.rglob('*.py')
        if f.name != 'setup.py' and ('test' in f.relative_to(root).parts) == tests
    ]


def keys(names: set[str], package: str) -> set[str]:
    out = set()
    for name in names - OPTIONAL - {package}:
        if name in ROS or name in LAYERS:
            out.add(name)
        else:
            assert name in KEYS, f'{package} imports {name}: add its rosdep key to KEYS'
            out.add(KEYS[name])
    return out


def declared(package: str, *tags: str) -> set[str]:
    root = ET.parse(WORKSPACE / package / 'package.xml').getroot()
    return {e.text.strip() for tag in tags for e in root.findall(tag)}


def test_every_package_is_layered():
    assert sorted(LAYERS) == PACKAGES


@pytest.mark.parametrize('package', PACKAGES)
def test_package_xml_declares_what_the_package_imports(package):
    code = keys(imports(python_files(package, tests=False)), package)
    tests = keys(imports(python_files(package, tests=True)), package)
    build_type = ET.parse(WORKSPACE / package / 'package.xml').getroot().find('export/build_type')
    if build_type.text == 'ament_python':
        assert declared(package, 'exec_depend', 'depend') == code
    runner = {'ament_cmake_pytest'} if build_type.text == 'ament_cmake' else set()
    expected = tests - code - declared(package, 'depend')
    assert declared(package, 'test_depend') == expected | runner


@pytest.mark.parametrize('package', PACKAGES)
def test_no_package_imports_one_above_it(package):
    used = imports(python_files(package, False) + python_files(package, True)) & set(LAYERS)
    above = {p for p in used - {package} if LAYERS[p] >= LAYERS[package]}
    assert not above, f'{package} imports {sorted(above)}'


@pytest.mark.parametrize('module', PURE)
def test_pure_cores_import_no_ros(module):
    path = WORKSPACE / module
    files = sorted(path.rglob('*.py')) if path.is_dir() else [path]
    assert files
    assert not imports(files) & NEEDS_RCLPY


def test_pip_only_keys_are_defined_for_rosdep_with_the_pinned_pypi_names():
    """rosdep/vsfuzzy.yaml defines every -pip key the packages use, and only those."""
    import yaml

    sources = yaml.safe_load((WORKSPACE.parent / 'rosdep' / 'vsfuzzy.yaml').read_text())
    used = {k for p in PACKAGES for k in declared(p, 'depend', 'exec_depend', 'test_depend')}
    assert sorted(sources) == sorted(k for k in used if k.endswith('-pip'))
    pinned = {
        line.split('==')[0].strip().lower()
        for line in (WORKSPACE.parent / 'requirements' / 'python.txt').read_text().splitlines()
        if '==' in line and not line.lstrip().startswith('#')
    }
    for key, platforms in sources.items():
        assert set(platforms) == {'debian', 'ubuntu'}, key
        for rule in platforms.values():
            (name,) = rule['pip']['packages']
            assert name.lower() in pinned, (
                f'{key}: {name} is not pinned in requirements/python.txt'
            )


def _console_scripts(setup_py: Path) -> list[str]:
    """Return the ``console_scripts`` entries of a setup.py, read with ``ast`` (not run)."""
    tree = ast.parse(setup_py.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    return [ast.literal_eval(v) for v in value.elts]
    return []


ENTRY_POINTS = [
    (p.parent.name, entry)
    for p in sorted((WORKSPACE).glob('*/setup.py'))
    for entry in _console_scripts(p)
]


def test_the_workspace_has_entry_points_to_check():
    assert len(ENTRY_POINTS) >= 10, ENTRY_POINTS


@pytest.mark.parametrize('package, entry', ENTRY_POINTS, ids=[e for _, e in ENTRY_POINTS])
def test_every_console_entry_point_names_a_module_and_function_that_exist(package, entry):
    import importlib

    name, _, target = (part.strip() for part in entry.partition('='))
    module_name, _, function = target.partition(':')
    assert module_name.split('.')[0] == package, f'{package}: {name} runs another package'
    module = importlib.import_module(module_name)
    assert callable(getattr(module, function, None)), f'{package}: {name} -> {target} is missing'
    inner = getattr(getattr(module, function), 'target', None)  # a node_entry: what it runs
    if inner is not None:
        run = getattr(importlib.import_module(inner[0]), inner[1], None)
        assert callable(run), f'{package}: {name} runs {inner[0]}.{inner[1]}, which is missing'
    names = [e.partition('=')[0].strip() for p, e in ENTRY_POINTS]
    assert names.count(name) == 1, f'two packages install an executable named {name}'


def test_setup_prunes_from_install_what_the_sources_dropped(tmp_path):
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        'prune_install', WORKSPACE.parent / 'scripts' / 'lib' / 'prune_install.py'
    )
    prune = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(prune)
    src = tmp_path / 'src' / 'pkg'
    (src / 'pkg' / 'kept').mkdir(parents=True)
    (src / 'package.xml').write_text('<package/>')
    (src / 'setup.py').write_text(
        "setup(entry_points={'console_scripts': ['run = pkg.entry:run']})"
    )
    for name in ('__init__.py', 'entry.py', 'kept/__init__.py'):
        (src / 'pkg' / name).write_text('')
    install = tmp_path / 'install'
    site = install / 'pkg' / 'lib' / 'python3.11' / 'site-packages' / 'pkg'
    (site / 'kept').mkdir(parents=True)
    (site / 'moved').mkdir()
    for name in ('__init__.py', 'entry.py', 'kept/__init__.py', 'gone.py', 'moved/a.py'):
        (site / name).write_text('')
    (site / 'data.yaml').write_text('')  # not a module: kept
    bin_dir = install / 'pkg' / 'lib' / 'pkg'
    bin_dir.mkdir(parents=True)
    generated = "from importlib.metadata import distribution\nload_entry_point('x')\n"
    for name in ('run', 'old'):
        (bin_dir / name).write_text(generated)
    (bin_dir / 'helper.sh').write_text('#!/bin/sh\n')  # installed on purpose: kept
    (src / 'config' / 'kept').mkdir(parents=True)
    (src / 'config' / 'kept' / 'a.yaml').write_text('')
    config = install / 'pkg' / 'share' / 'pkg' / 'config'
    (config / 'kept').mkdir(parents=True)
    (config / 'moved').mkdir()
    for name in ('kept/a.yaml', 'kept/gone.yaml', 'moved/b.yaml', 'layout.json'):
        (config / name).write_text('')  # only kept/a.yaml has a source
    (install / 'dropped' / 'share').mkdir(parents=True)  # a package src/ no longer has
    staged = tmp_path / 'build' / 'pkg' / 'build' / 'lib' / 'pkg'  # colcon installs from here
    staged.mkdir(parents=True)
    (staged / 'gone.py').write_text('')
    (staged / 'entry.py').write_text('')
    assert prune.main(tmp_path) == 0
    assert sorted(p.name for p in staged.iterdir()) == ['entry.py']
    assert sorted(p.name for p in bin_dir.iterdir()) == ['helper.sh', 'run']
    assert not (site / 'gone.py').exists() and not (site / 'moved').exists()
    assert (site / 'kept' / '__init__.py').exists() and (site / 'data.yaml').exists()
    assert sorted(str(p.relative_to(config)) for p in config.rglob('*')) == ['kept', 'kept/a.yaml']
    assert not (install / 'dropped').exists()


# ---- docs/architecture.md: the picture of the packages, generated from the manifests -----------
ARCHITECTURE = WORKSPACE.parent / 'docs' / 'architecture.md'


def architecture_picture() -> str:
    """Return the Mermaid picture of the packages: one box per layer, an arrow per dependency."""
    lines = ['```mermaid', 'graph BT']
    for layer in sorted(set(LAYERS.values())):
        members = sorted(p for p, n in LAYERS.items() if n == layer)
        lines.append(f'  subgraph layer{layer}[" "]')
        lines += [f'    {p}' for p in members]
        lines.append('  end')
    for package in PACKAGES:
        deps = declared(package, 'depend', 'exec_depend', 'build_depend') & set(LAYERS)
        lines += [f'  {package} --> {dep}' for dep in sorted(deps)]
    lines.append('```')
    return '\n'.join(lines)


def test_the_architecture_picture_is_the_manifests():
    """The picture in docs/architecture.md is what the package.xml files say: it cannot drift."""
    text = ARCHITECTURE.read_text()
    start = text.index('```mermaid')
    end = text.index('```', start + 3) + 3
    expected = architecture_picture()
    assert text[start:end] == expected, 'docs/architecture.md should hold:\n' + expected


def test_the_architecture_table_lists_every_package_and_the_layers_sentence_matches():
    text = ARCHITECTURE.read_text()
    listed = set(re.findall(r'^\| `([a-z0-9_]+)` \| ament_', text, re.M))
    assert listed == set(PACKAGES), sorted(set(PACKAGES) ^ listed)
    sentence = re.search(r'Layers, lowest first:(.*?);', text, re.S).group(1)
    groups = [re.findall(r'`([a-z0-9_]+)`', g) for g in sentence.split('→')]
    layers = sorted(set(LAYERS.values()))
    assert [sorted(g) for g in groups] == [
        sorted(p for p, n in LAYERS.items() if n == layer) for layer in layers
    ]
