"""What the tests share: paths, child processes, spinning an rclpy node, and the recorder's
peer (a reliable stream it must record in full)."""
from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent                   # the venv's console scripts
DATA = ROOT / "tests" / "data"
CONFIGS = ROOT / "evtol_planner" / "configs"
GUAM_CONFIG = CONFIGS / "lift_plus_cruise_guam.yaml"
PAPER_CODE_CONFIG = CONFIGS / "lift_plus_cruise_paper_code.yaml"

# re-simulations in tests whose bounds are 1e-4 or wider: on the nominal plan DOP853 at 1e-7
# lands within 3e-6 of rtol 1e-8 (the default) in 40 % of its time
RESIM_TOL = {"rtol": 1e-7, "atol": 1e-7}
# where the bounds are 1e-3 or wider: on the default 20-interval plan 1e-6 lands within 3e-7
# (energy), 3e-5 (final speed) and 4 mm of 1e-7 in 55 % of its time
RESIM_TOL_COARSE = {"rtol": 1e-6, "atol": 1e-6}


def start(args, log=None, env=None, **kwargs) -> subprocess.Popen:
    """A child process: ``args`` (a console script of the venv by its name, or a path), its
    output to ``log`` (a file) when given."""
    args = [str(a) for a in args]
    if (BIN / args[0]).exists():
        args[0] = str(BIN / args[0])
    if log is not None:
        kwargs.update(stdout=log, stderr=subprocess.STDOUT)
    return subprocess.Popen(args, env=env, **kwargs)


def stop(proc, sig=signal.SIGTERM, timeout=20):
    """Stops a child process: ``sig``, then SIGKILL if it has not exited within ``timeout``."""
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)
    return proc.returncode


def spin_for(node, seconds, cond=lambda: False, step_s: float = 0.01):
    """Spins ``node`` until ``cond()`` holds or ``seconds`` pass; → ``cond()``."""
    import rclpy
    end = time.monotonic() + seconds
    while time.monotonic() < end and not cond():
        rclpy.spin_once(node, timeout_sec=step_s)
    return cond()


def start_recorder(folder, *args):
    return start(["evtol-recorder", folder, *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


# DDS can match on the recorder's side later than on this one (20 of 2000 states lost once)
SETTLE_S = 1.0    # s after the publisher sees the recorder's subscription, before it publishes


def publish_states(node, count, rate_hz, during=None):
    """Publishes AircraftState with time_s = index at rate_hz (reliable, depth 1000) once the
    recorder has subscribed, and waits until the recorder has acknowledged every message.
    ``during(i)`` runs before message i is published; a true return stops the stream there (then
    nothing is awaited). The publisher stays alive (on the node) so that reliable delivery of the
    last messages completes."""
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from evtol_msgs.msg import AircraftState
    pub = node.create_publisher(AircraftState, "/sim/state", QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    assert spin_for(node, 30, lambda: pub.get_subscription_count() >= 1, step_s=0.1), "recorder did not subscribe"
    time.sleep(SETTLE_S)
    t0 = time.monotonic()
    for i in range(count):
        target = t0 + i / rate_hz
        while time.monotonic() < target:
            time.sleep(max(0.0, target - time.monotonic()) * 0.9)
        if during is not None and during(i):
            return pub, i
        pub.publish(AircraftState(time_s=float(i), h_m=100.0 + i))
    assert pub.wait_for_all_acked(Duration(seconds=20)), "the recorder did not acknowledge every message"
    return pub, count
