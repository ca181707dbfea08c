"""The bridge node holds one backend and names none: the buses are found by name in a registry."""

from pathlib import Path
import re

BRIDGE = Path(__file__).resolve().parents[1] / 'scara_hardware' / 'bridge.py'
# What a module that knows its buses says: their names, their types, their parameters.
BUS_WORDS = re.compile(
    r'canopen|cia ?402|board|link(?!_lost)|\bcan_|\bsdo\b|\bpdo\b|emcy|udp|serial|dac', re.I
)


def code_lines() -> list[str]:
    return BRIDGE.read_text().splitlines()


def test_the_bridge_module_names_no_bus():
    named = [(i + 1, line) for i, line in enumerate(code_lines()) if BUS_WORDS.search(line)]
    assert named == [], named


def test_the_bridge_module_mentions_a_backend_at_most_three_times():
    lines = [(i + 1, line) for i, line in enumerate(code_lines()) if 'backend' in line.lower()]
    assert 1 <= len(lines) <= 3, lines
