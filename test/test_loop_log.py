"""quad_rbf_ipid.loop_log says what rclpy's logger says (severity, name, function, file, line, message)
at a fraction of its cost, and throttles as ``throttle_duration_sec`` does.

The reference is rclpy's own ``RcutilsLogger``: each line below is said twice from the same source
line, once through each, in a child process whose console format prints every field of the record.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

pytest.importorskip("rclpy")

FORMAT = "{severity}|{name}|{function_name}|{file_name}|{line_number}|{message}"

CHILD = r'''
import time, rclpy
from quad_rbf_ipid import loop_log
rclpy.init()
node = rclpy.create_node("loop_log_probe")
lg = node.get_logger()

def info_site(fast):
    (loop_log.info(lg, "applied k = 7") if fast else lg.info("applied k = 7"))

def warn_site(fast):
    (loop_log.warn(lg, "odometry late") if fast else lg.warning("odometry late"))

def error_site(fast):
    (loop_log.error(lg, "publish failed") if fast else lg.error("publish failed"))

for site in (info_site, warn_site, error_site):
    site(False)
    site(True)

def flood():
    for _ in range(5):
        loop_log.warn(lg, "rejecting", throttle_s=0.5)

flood()                   # one line said, four held back
time.sleep(0.6)
flood()                   # the period has passed: one more
lg.set_level(rclpy.logging.LoggingSeverity.WARN)
loop_log.info(lg, "below the level")
t0 = time.perf_counter_ns()
for _ in range(200):
    loop_log.warn(lg, "timed", throttle_s=60.0)
print("cost_ns", (time.perf_counter_ns() - t0) // 200, flush=True)
node.destroy_node()
rclpy.shutdown()
'''


def test_lines_match_rclpys_logger_and_throttle(ros_env, tmp_path):
    env = dict(ros_env, RCUTILS_CONSOLE_OUTPUT_FORMAT=FORMAT, RCUTILS_COLORIZED_OUTPUT="0")
    r = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.count("|") == 5]
    said = [ln.split("|") for ln in lines]
    # each of the three sites: rclpy's line, then loop_log's: every field equal
    for i, (severity, function) in enumerate((("INFO", "info_site"), ("WARN", "warn_site"),
                                              ("ERROR", "error_site"))):
        ref, fast = said[2 * i], said[2 * i + 1]
        assert ref == fast, (ref, fast)
        assert ref[0] == severity and ref[1] == "loop_log_probe" and ref[2] == function
    throttled = [s for s in said if s[5] == "rejecting"]
    assert len(throttled) == 2, lines          # five calls within 0.5 s: one line; after 0.6 s: one more
    assert all(s[2] == "flood" for s in throttled)
    assert not [s for s in said if s[5] == "below the level"]
    assert len([s for s in said if s[5] == "timed"]) == 1
