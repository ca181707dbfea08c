"""
Every test of the workspace asserts something: a test function without an assertion cannot fail.

Read with ``ast``: a ``test*`` function (module level or in a class) must contain an ``assert``, a
``raise``, a ``pytest.raises`` / ``pytest.fail`` / ``pytest.warns``, or call a function of its
module that does (followed through helpers).  A test that only calls code and trusts it not to
raise is refused: say what it must do.
"""

import ast
from pathlib import Path

import pytest

WORKSPACE = Path(__file__).resolve().parents[2]
CHECKS = {'raises', 'fail', 'warns'}


def _functions(tree: ast.Module) -> dict[str, ast.FunctionDef]:
    return {n.name: n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}


def _asserts(fn: ast.FunctionDef, helpers: dict, seen: frozenset = frozenset()) -> bool:
    for node in ast.walk(fn):
        if isinstance(node, (ast.Assert, ast.Raise)):
            return True
        if isinstance(node, ast.Call):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, 'id', '')
            if name in CHECKS:
                return True
            helper = helpers.get(name)
            if helper is not None and helper is not fn and name not in seen:
                if _asserts(helper, helpers, seen | {name}):
                    return True
    return False


def silent_tests(path: Path) -> list[str]:
    """Return the test functions of a file that assert nothing, as 'name:line'."""
    tree = ast.parse(path.read_text())
    helpers = _functions(tree)
    tests = []
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            tests.append(node)
        elif isinstance(node, ast.ClassDef):
            tests += [n for n in node.body if isinstance(n, ast.FunctionDef)]
    silent = [t for t in tests if t.name.startswith('test') and not _asserts(t, helpers)]
    return [f'{t.name}:{t.lineno}' for t in silent]


FILES = sorted(WORKSPACE.glob('*/test/**/test_*.py'))


def test_the_check_tells_a_silent_test(tmp_path):
    sample = tmp_path / 'test_sample.py'
    sample.write_text(
        'import pytest\n'
        'def check(x):\n    assert x\n'
        'def test_checked():\n    check(1)\n'
        'def test_raises():\n    with pytest.raises(ValueError):\n        int("x")\n'
        'def test_silent():\n    int("1")\n'
        'class TestA:\n    def test_also_silent(self):\n        pass\n'
    )
    assert silent_tests(sample) == ['test_silent:9', 'test_also_silent:12']


@pytest.mark.parametrize('path', FILES, ids=[str(p.relative_to(WORKSPACE)) for p in FILES])
def test_every_test_function_asserts(path):
    assert silent_tests(path) == []
