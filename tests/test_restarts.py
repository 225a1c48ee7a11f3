"""Node restarts during a run (issue 7): ``evtol-planner run`` supervises its children; a
killed sim or planner is restarted, the rest keeps running, and the run reports what happened
(exit code 6, a fault line per event, the summary up to the first fault in flight)."""
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import stop

BIN = Path(sys.executable).parent


def _children(pid):
    """pid → {command-name: pid} of its direct children."""
    out = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == pid and len(cmdline) > 1:
            out[Path(cmdline[1].decode()).name] = int(entry.name)
    return out


def _run_until(proc, pattern, lines, timeout):
    """Reads the run's output until a line matches ``pattern``."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        if re.search(pattern, line):
            return line
    raise AssertionError(f"no line matching {pattern!r} within {timeout} s:\n{''.join(lines)}")


@pytest.mark.parametrize("victim, when", [("evtol-sim-node", "flying"), ("evtol-planner-node", "flying"),
                                          ("evtol-planner-node", "solving")])
def test_run_survives_a_killed_node_and_reports_it(victim, when):
    """The paper-code aircraft at 20 intervals solves in seconds (the default aircraft's
    stalling polar takes ~80 s at 20 intervals); the fault handling does not depend on it."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    config = Path(__file__).parents[1] / "evtol_planner" / "configs" / "lift_plus_cruise_paper_code.yaml"
    proc = subprocess.Popen([str(BIN / "evtol-planner"), "run", "--config", str(config), "--intervals", "20",
                             "--fly-seconds", "5"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    try:
        # "solving" is printed from the first feedback on: the planner is mid-solve then
        _run_until(proc, r"\[run\] solving" if when == "solving" else r"\[run\] flying", lines, 240)
        if when == "flying":
            time.sleep(2.0)
        pid = _children(proc.pid)[victim]
        os.kill(pid, signal.SIGKILL)
        rest, _ = proc.communicate(timeout=240)
        lines.append(rest)
    finally:
        stop(proc, signal.SIGINT, timeout=30)
    text = "".join(lines)
    print(text)
    name = "sim" if victim == "evtol-sim-node" else "planner"
    assert re.search(rf"\[run\] fault: the {name} process exited with code -9 .* restarted it \(restart 1 of 3\)", text)
    assert proc.returncode == 6, text
    assert "[run] flown" in text and "fault(s) during the run" in text
    if when == "solving":
        assert "sending the goal again" in text and "[run] plan: " in text
    after = int(re.search(r"/sim/state messages after the last fault: (\d+)", text).group(1))
    if name == "sim" or when == "solving":
        assert after > 100, "the restarted sim (or the sim after a re-planned goal) did not fly"
    else:
        assert after > 100, "the sim stopped publishing after the planner died (it should hold and go on)"
    assert not _children(proc.pid)        # everything stopped at the end
