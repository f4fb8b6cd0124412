"""Log lines said from the 1 kHz loop, without rclpy's caller lookup.

rclpy's ``node.get_logger().info(msg)`` (``RcutilsLogger.log``, rclpy 7.1 of the Jazzy wheels) finds
its caller with ``inspect.getframeinfo`` and ``os.path.realpath`` on every frame up from the call,
each call: ~350 us of Python here (measured: 200 calls, the same with rosout, stdout or the log
file disabled, so the sinks are not what costs).  A realtime node that says one line at the step of
a live parameter set then answers the next sample ~0.35 ms later; with a ``ros2 param set`` every
second that was a third to two thirds of the late answers it caused (issue #23,
doc/scheduling.md).

:func:`log_line` hands the same record to the same rcutils call rclpy makes
(``rclpy_logging_rcutils_log``: severity, logger name, message, function, file, line), with the
caller taken from ``sys._getframe`` and its file made absolute once per code object (~12 us).
What reaches the console, ``/rosout`` and the log file is what ``get_logger().info`` gives.  Throttling
(``throttle_s``, as rclpy's ``throttle_duration_sec``) is checked before anything else, so a flood of
rejected messages costs a dictionary lookup each, where rclpy looked the caller up every time.
Where rclpy's C extension is not there (``--help``, docs), the call falls back to ``logger.log``.
"""

from __future__ import annotations

import os
import sys
import time
from types import CodeType
from typing import Any

#: absolute file path per code object (a loop says its lines from a handful of places)
_FILES: dict[CodeType, str] = {}
#: throttled call sites: (logger name, code, instruction offset) -> monotonic time [s] of the last line said
_LAST: dict[tuple[str, CodeType, int], float] = {}

try:
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.logging import LoggingSeverity

    _LOG = getattr(_rclpy, "rclpy_logging_rcutils_log", None)
    INFO, WARN, ERROR = LoggingSeverity.INFO, LoggingSeverity.WARN, LoggingSeverity.ERROR
except ImportError:  # pragma: no cover - rclpy not installed (docs, --help)
    _LOG = None
    INFO, WARN, ERROR = 20, 30, 40


def log_line(logger: Any, message: str, severity: Any = INFO, *, throttle_s: float | None = None,
             _depth: int = 1) -> bool:
    """Say ``message`` through ``logger`` (an rclpy ``RcutilsLogger``) at ``severity``, attributed to the
    caller's function, file and line, as ``logger.log(message, severity)`` would; ``throttle_s``: at most
    one line per this many seconds (steady clock) from this call site, the first one said, as rclpy's
    ``throttle_duration_sec``.  Returns whether the line was said."""
    frame = sys._getframe(_depth)
    code = frame.f_code
    if throttle_s is not None:
        key = (getattr(logger, "name", ""), code, frame.f_lasti)
        now = time.monotonic()
        last = _LAST.get(key)
        if last is not None and now - last < throttle_s:
            return False
        _LAST[key] = now
    if _LOG is None or not hasattr(logger, "is_enabled_for"):
        logger.log(message, severity)
        return True
    if not logger.is_enabled_for(severity):
        return False
    path = _FILES.get(code)
    if path is None:
        path = _FILES[code] = os.path.abspath(code.co_filename)
    _LOG(LoggingSeverity(severity), logger.name, message, code.co_name, path, frame.f_lineno)
    return True


def info(logger: Any, message: str, *, throttle_s: float | None = None) -> bool:
    """:func:`log_line` at INFO, attributed to the caller of this function."""
    return log_line(logger, message, INFO, throttle_s=throttle_s, _depth=2)


def warn(logger: Any, message: str, *, throttle_s: float | None = None) -> bool:
    """:func:`log_line` at WARN, attributed to the caller of this function."""
    return log_line(logger, message, WARN, throttle_s=throttle_s, _depth=2)


def error(logger: Any, message: str, *, throttle_s: float | None = None) -> bool:
    """:func:`log_line` at ERROR, attributed to the caller of this function."""
    return log_line(logger, message, ERROR, throttle_s=throttle_s, _depth=2)
