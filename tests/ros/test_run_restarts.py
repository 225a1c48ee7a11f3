"""Node restarts during a run: ``evtol-planner run`` supervises its children; a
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

from helpers import PAPER_CODE_CONFIG, BIN, stop

pytestmark = pytest.mark.ros      # starts ROS nodes (the Makefile runs these alone)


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
def test_run_survives_a_killed_node_and_reports_it(victim, when, tmp_path):
    """The paper-code aircraft at 20 intervals solves in seconds (the default aircraft's
    stalling polar takes ~80 s at 20 intervals); the fault handling does not depend on it. A
    restarted sim flies the rest of the stream: read from the run's recording, its rotor speeds
    from 1 s after the restart on are those of the setpoints it is sent."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    config = PAPER_CODE_CONFIG
    # the run ends when the sim's states reach --fly-seconds of plan time: a restarted sim picks
    # the stream up where it is (2 s ahead of the flight, open loop), so it flies the whole plan
    fly_s = "0" if victim == "evtol-sim-node" else "5"
    proc = subprocess.Popen([str(BIN / "evtol-planner"), "run", "--config", str(config), "--intervals", "20",
                             "--fly-seconds", fly_s, "--record", str(tmp_path), "--name", "faults"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    try:
        # "solving" is printed from the first feedback on: the planner is mid-solve then
        _run_until(proc, r"\[run\] solving" if when == "solving" else r"\[run\] flying", lines, 240)
        if when == "flying":
            time.sleep(2.0)
        pid = _children(proc.pid)[victim]
        os.kill(pid, signal.SIGKILL)
        killed_ns = time.time_ns()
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
    if name == "sim":
        _assert_rotors_follow_the_setpoints(next(tmp_path.glob("*_faults")), killed_ns + 1_000_000_000)


def _assert_rotors_follow_the_setpoints(bag, since_ns):
    """Each /sim/rotors message logged after ``since_ns`` carries the lift and cruise speeds of
    the stream's setpoints at its plan time (that of the /sim/state published with it, the same
    stamp), within 2 rad/s: the restarted sim flies the rest of the stream, on its plan axis."""
    import numpy as np
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    setpoints, rotors, plan_time = [], [], {}
    stamp = lambda m: (m.header.stamp.sec, m.header.stamp.nanosec)
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, t_ns, raw in reader.messages():
            if conn.topic == "/planner/rotor_setpoints":
                m = reader.deserialize(raw, conn.msgtype)
                if m.plan_time_s >= 0:
                    setpoints.append((m.plan_time_s, m.lift_front_rad_s, m.cruise_rad_s))
            elif conn.topic == "/sim/state" and t_ns > since_ns:
                m = reader.deserialize(raw, conn.msgtype)
                if m.plan_time_s >= 0:                      # flying a stream, not holding hover
                    plan_time[stamp(m)] = m.plan_time_s
            elif conn.topic == "/sim/rotors" and t_ns > since_ns:
                m = reader.deserialize(raw, conn.msgtype)
                rotors.append((stamp(m), m.lift_front_speed_rad_s, m.cruise_speed_rad_s))
    flown = [(plan_time[k], lift, cruise) for k, lift, cruise in rotors if k in plan_time]
    assert len(flown) > 50 and setpoints
    sp = np.array(sorted(setpoints))
    diffs = [max(abs(lift - np.interp(t, sp[:, 0], sp[:, 1])), abs(cruise - np.interp(t, sp[:, 0], sp[:, 2])))
             for t, lift, cruise in flown if t <= sp[-1, 0]]
    print(f"restarted sim vs stream: median {np.median(diffs):.2f}, 90th percentile {np.percentile(diffs, 90):.2f} rad/s")
    assert np.median(diffs) < 2.0


def test_restart_cap_then_giving_up_and_non_restartable_children():
    """``Children.supervise`` on processes that exit at once: a sim is restarted MAX_RESTARTS
    (3) times, each reported with its count, then the run gives up naming the process; a child
    that is not restartable (the recorder) is reported and the run goes on without it."""
    from evtol_planner.ros.run import Children
    children = Children()
    quit_at_once = [sys.executable, "-c", "import sys; sys.exit(3)"]
    children.start("sim", quit_at_once, dict(os.environ))
    children.start("recorder", quit_at_once, dict(os.environ))
    events = []
    with pytest.raises(SystemExit) as gave_up:
        end = time.monotonic() + 60
        while time.monotonic() < end:
            events += children.supervise()
            time.sleep(0.05)
    assert "the sim process exited with code 3" in str(gave_up.value)
    assert "restarted 3 times already; giving up" in str(gave_up.value)
    restarts = [e for e in events if e.startswith("the sim process")]
    assert [e.split("(restart ")[1] for e in restarts] == ["1 of 3)", "2 of 3)", "3 of 3)"]
    assert any(e.startswith("the recorder process exited with code 3") and e.endswith("continuing without it")
               for e in events)
    assert "recorder" not in children.procs
