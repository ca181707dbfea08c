"""One /diagnostics status from a node's state: level, message and key/values (diagnostic_msgs)."""

from __future__ import annotations

from typing import Any, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

__all__ = ['diagnostic_array']

LEVELS = {
    'ok': DiagnosticStatus.OK,
    'warn': DiagnosticStatus.WARN,
    'error': DiagnosticStatus.ERROR,
}
MAX_VALUE = 200  # characters of a value (a fault text quoting a hostile input stays short)


def diagnostic_array(
    stamp, name: str, hardware_id: str, level: str, message: str, values: Mapping[str, Any]
) -> DiagnosticArray:
    """Return a DiagnosticArray of one status; ``level`` 'ok', 'warn' or 'error'."""
    status = DiagnosticStatus(
        level=LEVELS[level],
        name=name,
        hardware_id=hardware_id,
        message=message,
        values=[KeyValue(key=k, value=str(v)[:MAX_VALUE]) for k, v in values.items()],
    )
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = stamp
    return msg
