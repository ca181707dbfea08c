"""
Docs as tests: every command in the README's and docs/'s code blocks exists and takes its options.

Each ``scripts/X`` or ``ros2 run PACKAGE EXECUTABLE`` line of a ``bash`` block is checked against
the installed program: the program exists, and every ``--option`` the line uses appears in its
``--help``; a node's ``-p NAME:=VALUE`` names a parameter the node declares; a scenario is a
shipped one.  ``scripts/ros2`` lines are parsed by the fallback CLI offline: the verb is provided,
a service type exists and the YAML request fills it, a parameter exists on the node it is set on.
A bare ``ros2`` command (no ros2cli on the PyPI install) is an error: the docs use
``scripts/ros2``.  Lines that call other programs (``source``, ``colcon``, ``pip``, ``export``...)
are not checked.  And nothing a user reads points outside the repository or at an internal issue.
"""

from functools import lru_cache
from pathlib import Path
import re
import shlex
import subprocess

import pytest
from vsfuzzy_ros.processes import executable_path

ROOT = Path(__file__).resolve().parents[3]
DOCS = [ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md'))]
NODES = {  # executable -> (module with SPECS, node name)
    ('scara_sim', 'sim'): ('scara_sim.settings', 'sim'),
    ('scara_hardware', 'hardware_bridge'): ('scara_hardware.bridge_settings', 'hardware_bridge'),
    ('vsfuzzy_controller', 'controller'): ('vsfuzzy_controller.settings', 'controller'),
    ('path_planner', 'planner'): ('path_planner.settings', 'planner'),
}
NOT_CHECKED = {
    'source',
    'export',
    'colcon',
    'pip',
    'rosdep',
    'echo',
    'cd',
    'git',
    'sudo',
    'd=$(mktemp',
}


def commands():
    """(file, line number, command words) of every checked command in a bash block."""
    out = []
    for doc in DOCS:
        lines = doc.read_text().splitlines()
        inside, pending, start = False, '', 0
        for n, line in enumerate(lines, 1):
            if line.startswith('```'):
                inside = line.strip() in ('```bash', '```sh', '```console') and not inside
                continue
            if not inside:
                continue
            text = re.split(r'\s#\s|\s#$|^#', line, maxsplit=1)[0].rstrip()
            if pending:
                text = pending + ' ' + text.strip()
            else:
                start = n
            if text.endswith('\\'):
                pending = text[:-1]
                continue
            pending = ''
            if not text.strip():
                continue
            text = text.strip().removeprefix('$ ')
            try:
                words = shlex.split(text)
            except ValueError as exc:
                out.append((doc.name, start, ['<unparsable>', text, str(exc)]))
                continue
            if words and words[0] not in NOT_CHECKED and not words[0].startswith(('#', '[', '(')):
                out.append((doc.name, start, words))
    return out


CASES = commands()


def program_of(words):
    """Return (package, executable, arguments) the command runs, or None if not ours."""
    first = words[0]
    if first.startswith('scripts/'):
        script = ROOT / first
        assert script.is_file() and script.stat().st_mode & 0o111, f'{first} does not exist'
        m = re.search(r'ros2run" (\S+) (\S+)', script.read_text())
        return (m.group(1), m.group(2), words[1:]) if m else (None, first, words[1:])
    if first == 'ros2':
        assert words[1:2] == ['run'], (
            f'`{" ".join(words)}`: there is no ros2 command on the PyPI install; use scripts/ros2'
        )
        return words[2], words[3], words[4:]
    return None


@lru_cache(maxsize=None)
def help_text(package: str, executable: str) -> str:
    path = executable_path(package, executable)
    res = subprocess.run(
        [str(path), '--help'], capture_output=True, text=True, timeout=60, cwd=ROOT
    )
    assert res.returncode == 0, f'{package} {executable} --help: {res.stderr}'
    return res.stdout + res.stderr


def node_parameters(package: str, executable: str) -> set[str]:
    import importlib

    module, _ = NODES[(package, executable)]
    return {s.name for s in importlib.import_module(module).SPECS} | {'use_sim_time'}


def check_ros_args(package, executable, args, where):
    if '--ros-args' not in args:
        return
    ros = args[args.index('--ros-args') + 1 :]  # noqa: E203 - ruff's slice spacing
    names = [
        ros[i + 1].split(':=')[0] for i, a in enumerate(ros) if a == '-p' and i + 1 < len(ros)
    ]
    if (package, executable) in NODES:
        unknown = sorted(set(names) - node_parameters(package, executable))
        assert not unknown, f'{where}: {executable} has no parameter(s) {unknown}'


def option_in_help(option: str, text: str) -> bool:
    """Whether ``--option`` is one of the help's options (a whole word: not ``--live-wait``)."""
    return re.search(rf'(?<![\w-]){re.escape(option)}(?![\w-])', text) is not None


def test_an_option_is_matched_whole():
    text = 'usage: x [--live-wait S] [--out OUT]\n  --out OUT, -o OUT  where'
    assert option_in_help('--out', text) and option_in_help('--live-wait', text)
    assert not option_in_help('--live', text) and not option_in_help('--ou', text)


def check_options(package, executable, args, where):
    before = args[: args.index('--ros-args')] if '--ros-args' in args else args
    text = help_text(package, executable)
    for word in before:
        option = word.split('=')[0]
        if option.startswith('--') and option not in ('--help',):
            assert option_in_help(option, text), f'{where}: {executable} has no option {option}'
    if executable in ('experiment',) and before and not before[0].startswith('-'):
        from vsfuzzy_scenarios.scenario import list_scenarios

        name = before[0]
        assert name in list_scenarios() or (ROOT / name).exists(), f'{where}: no scenario {name}'


def check_ros2_fallback(args, where):
    import yaml
    from vsfuzzy_ros.ros2cli import interface_class, parser, set_message_fields, VERBS

    assert args and args[0] in VERBS, f'{where}: scripts/ros2 {args[:1]} is not provided'
    o = parser().parse_args(args)
    if args[:2] == ['service', 'call']:
        cls = interface_class(o.service_type, 'srv')
        set_message_fields(cls.Request(), yaml.safe_load(o.values or '{}'))
    if args[0] == 'param' and args[1] in ('get', 'set', 'describe'):
        node = o.node_name.strip('/')
        owners = {n: key for key, (_, n) in NODES.items()}
        assert node in owners, f'{where}: no node {node} in this project'
        assert o.parameter_name in node_parameters(*owners[node]), (
            f'{where}: {node} has no parameter {o.parameter_name}'
        )


@pytest.mark.parametrize('doc, line, words', CASES, ids=[f'{d}:{n}:{w[0]}' for d, n, w in CASES])
def test_every_documented_command_exists_and_takes_its_options(doc, line, words):
    where = f'{doc}:{line}'
    assert words[0] != '<unparsable>', f'{where}: {words[1]} ({words[2]})'
    program = program_of(words)
    if program is None:
        return
    package, executable, args = program
    if executable == 'scripts/env':
        return  # a shell with the workspace sourced: runs what follows
    if package is None:  # scripts of their own (setup, test): their --help must work
        res = subprocess.run(
            [str(ROOT / executable), '--help'],
            capture_output=True,
            text=True,
            timeout=120,
            cwd=ROOT,
        )
        assert res.returncode == 0, f'{where}: {executable} --help: {res.stderr}'
        return
    if (package, executable) == ('vsfuzzy_ros', 'ros2cli'):
        check_ros2_fallback(args, where)
        return
    check_options(package, executable, args, where)
    check_ros_args(package, executable, args, where)


def test_the_docs_have_commands_to_check():
    assert len(CASES) >= 30, CASES


OUTSIDE = re.compile(r'\.\./shared|shared/DESIGN|shared/paper|\bissues? \d+\b|\(issue \d+\)')


@pytest.mark.parametrize('doc', DOCS, ids=[d.name for d in DOCS])
def test_what_a_user_reads_points_only_inside_the_repository(doc):
    bad = [
        f'{doc.name}:{n}: {line.strip()}'
        for n, line in enumerate(doc.read_text().splitlines(), 1)
        if OUTSIDE.search(line)
    ]
    assert not bad, '\n'.join(bad)


@pytest.mark.parametrize('doc', DOCS, ids=[d.name for d in DOCS])
def test_every_relative_link_of_the_docs_exists(doc):
    missing = []
    for target in re.findall(r'\]\(([^)#\s]+)', doc.read_text()):
        if '://' in target or target.startswith('mailto:'):
            continue
        if not (doc.parent / target).exists():
            missing.append(target)
    assert not missing, f'{doc.name} links to {missing}'


MACHINE_PATHS = re.compile(r'(?<![\w.$])(/tmp/|/var/tmp/|/home/\w|/root/|/Users/\w|/work/)')


def test_no_committed_file_holds_a_machine_specific_path():
    """Temporary and home folders of the machine a file was made on (e.g. a tuner's --out)."""
    files = subprocess.run(
        ['git', 'ls-files'], capture_output=True, text=True, cwd=ROOT, check=True
    ).stdout.split()
    bad = []
    for name in files:
        path = ROOT / name
        if path == Path(__file__) or not path.is_file() or path.stat().st_size > 2_000_000:
            continue
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        for n, line in enumerate(text.splitlines(), 1):
            if MACHINE_PATHS.search(line):
                bad.append(f'{name}:{n}: {line.strip()[:120]}')
    assert not bad, '\n'.join(bad)
