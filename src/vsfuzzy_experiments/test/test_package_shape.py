"""
The shape of the packages: a concern each, a screen per function, no import circle.

None holds over 3,000 lines of Python without tests, no function is over 80 lines, no module
imports itself through others, and the two emulators never import each other.

Checked with ``ast`` (nothing is imported) over every package of the workspace that holds
Python (``PACKAGES``: found, not listed, so a new package is held to it from its first commit).
"""

import ast
from pathlib import Path

import pytest

WORKSPACE = Path(__file__).resolve().parents[2]
# Every package of the workspace with Python in it (the messages package has none).
PACKAGES = sorted(
    p.parent.name
    for p in WORKSPACE.glob('*/package.xml')
    if any((p.parent / p.parent.name).glob('*.py'))
)
MAX_LINES = 3000
MAX_FUNCTION_LINES = 80


def sources(package: str, tests: bool = False) -> list[Path]:
    root = WORKSPACE / package
    return sorted(
        f
        for f in root.rglob('*.py')
        if f.name != 'setup.py' and ('test' in f.relative_to(root).parts) == tests
    )


def module_name(package: str, path: Path) -> str:
    parts = list(path.relative_to(WORKSPACE / package).with_suffix('').parts)
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def imported_modules(package: str, path: Path) -> set[str]:
    """Return the workspace modules ``path`` imports (relative imports resolved)."""
    here = module_name(package, path).split('.')
    if path.name != '__init__.py':
        here = here[:-1]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                base = '.'.join(here[: len(here) - node.level + 1] + ([base] if base else []))
            out.add(base)
            out |= {f'{base}.{a.name}' for a in node.names}
    return out


def graph() -> dict[str, set[str]]:
    modules = {
        module_name(p, f): (p, f) for p in PACKAGES for f in sources(p)
    }
    return {
        m: {i for i in imported_modules(p, f) if i in modules and i != m}
        for m, (p, f) in modules.items()
    }


def test_every_package_with_python_is_held_to_the_shape():
    assert {'vsfuzzy_controller', 'vsfuzzy_experiments', 'scara_sim'} <= set(PACKAGES)
    assert 'vsfuzzy_msgs' not in PACKAGES and len(PACKAGES) >= 15, PACKAGES


@pytest.mark.parametrize('package', PACKAGES)
def test_a_package_holds_at_most_3000_lines_of_python_without_tests(package):
    lines = sum(len(f.read_text().splitlines()) for f in sources(package))
    assert 0 < lines <= MAX_LINES, lines


@pytest.mark.parametrize('package', PACKAGES)
def test_no_function_is_longer_than_80_lines(package):
    long = [
        f'{f.relative_to(WORKSPACE)}:{n.lineno} {n.name} ({n.end_lineno - n.lineno + 1} lines)'
        for f in sources(package) + sources(package, tests=True)
        for n in ast.walk(ast.parse(f.read_text(), str(f)))
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))
        and n.end_lineno - n.lineno + 1 > MAX_FUNCTION_LINES
    ]
    assert long == []


def test_no_import_circle_between_modules():
    edges = graph()
    state: dict[str, int] = {}  # 1: on the path, 2: done
    circles = []

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for n in sorted(edges[m]):
            if state.get(n) == 1:
                circles.append(path[path.index(n):] + [n] if n in path else [m, n])
            elif n not in state:
                visit(n, path + [n])
        state[m] = 2

    for m in sorted(edges):
        if m not in state:
            visit(m, [m])
    assert circles == []


def test_the_two_emulators_never_import_each_other():
    edges = graph()
    board, cia402 = 'scara_fake_hardware.device_emulator', 'scara_fake_hardware.cia402_emulator'
    assert board in edges and cia402 in edges
    assert cia402 not in edges[board] and board not in edges[cia402]
