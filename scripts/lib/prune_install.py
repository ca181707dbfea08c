"""
Remove from install/ (and colcon's staging in build/) what the sources no longer have.

colcon copies a Python package's modules and writes a script per console entry point, but never
removes one: a module moved to another package, or an executable dropped from setup.py, would stay
importable and runnable from install/ and hide the move until a fresh clone fails.  This removes,
for each package of src/: the console scripts setup.py no longer declares, and the installed
(and staged: build/PKG/build/lib) modules and folders with no source file, the installed config
files (share/PKG/config) with none; and the install folder of a package src/ no longer has.  Run by scripts/setup after colcon build; it prints each
removal.
"""

from __future__ import annotations

import ast
from pathlib import Path
import shutil
import sys


def console_scripts(setup_py: Path) -> set[str]:
    for node in ast.walk(ast.parse(setup_py.read_text())):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    return {ast.literal_eval(v).partition('=')[0].strip() for v in value.elts}
    return set()


def _generated(script: Path) -> bool:
    """Tell whether setuptools wrote this console script (not a file installed on purpose)."""
    return 'load_entry_point' in script.read_text(errors='replace')


def prune_package(src: Path, install: Path) -> list[Path]:
    removed = []
    name = src.name
    lib = install / 'lib' / name
    if lib.is_dir():
        keep = console_scripts(src / 'setup.py')
        for script in lib.iterdir():
            if script.is_file() and script.name not in keep and _generated(script):
                removed.append(script)
    # colcon's ament_python build copies the modules to build/<pkg>/build/lib first and installs
    # from there: a stale copy there comes back with every build.
    staged = [install.parent.parent / 'build' / name / 'build' / 'lib' / name]
    for site in [*install.glob(f'lib/python*/site-packages/{name}'), *staged]:
        if not site.is_dir():
            continue
        for path in sorted(site.rglob('*'), reverse=True):
            rel = path.relative_to(site)
            if '__pycache__' in rel.parts:
                continue
            source = src / name / rel
            if path.is_file() and path.suffix == '.py' and not source.exists():
                removed.append(path)
            elif path.is_dir() and not source.exists():
                removed.append(path)
    # Its config files (share/<pkg>/config is the source's config/ in every package): a scenario
    # or a layout moved to another package would stay installed where the old docs point.
    config = install / 'share' / name / 'config'
    if config.is_dir():
        for path in sorted(config.rglob('*'), reverse=True):
            source = src / 'config' / path.relative_to(config)
            if not source.exists():
                removed.append(path)
        if not (src / 'config').exists():
            removed.append(config)
    return removed


def main(root: Path) -> int:
    src, install = root / 'src', root / 'install'
    packages = {p.parent.name: p.parent for p in src.glob('*/package.xml')}
    removed = []
    for name, path in packages.items():
        if (path / 'setup.py').is_file():
            removed += prune_package(path, install / name)
    for folder in install.iterdir() if install.is_dir() else ():
        if folder.is_dir() and folder.name not in packages and (folder / 'share').is_dir():
            removed.append(folder)
    for path in removed:
        print(f'removed from install/ (no longer in src/): {path.relative_to(root)}')
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        elif path.exists():
            path.unlink()
    return 0


if __name__ == '__main__':
    sys.exit(main(Path(sys.argv[1]).resolve()))
