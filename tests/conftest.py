import itertools
import os
import signal
import subprocess

import pytest
from hypothesis import settings

# every ROS test stays on loopback, each on a ROS domain of its own, from a range that the demo
# (42), CI's default (77) and the benchmarks do not use
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
TEST_DOMAINS = range(100, 200)
_start = (os.getpid() * 37) % len(TEST_DOMAINS)      # another run at the same time starts elsewhere
_domains = itertools.cycle(list(TEST_DOMAINS[_start:]) + list(TEST_DOMAINS[:_start]))

# re-simulations in tests whose bounds are 1e-4 or wider: on the nominal plan DOP853 at 1e-7
# lands within 3e-6 of rtol 1e-8 (the default) in 40 % of its time
RESIM_TOL = {"rtol": 1e-7, "atol": 1e-7}

# property tests: derandomized in CI (the same examples every run), otherwise random with the
# failing example's seed printed
settings.register_profile("ci", derandomize=True, print_blob=True)
settings.register_profile("dev", print_blob=True)
settings.load_profile("ci" if os.environ.get("CI") else "dev")


@pytest.fixture(autouse=True)
def ros_domain(request):
    """A fresh ROS_DOMAIN_ID for every test, so that no test sees another's nodes (a
    module-scoped ROS fixture keeps the domain of the first test that set it up)."""
    domain = str(next(_domains))
    os.environ["ROS_DOMAIN_ID"] = domain
    yield domain


def spin_for(node, seconds, cond=lambda: False):
    """Spins ``node`` until ``cond()`` holds or ``seconds`` pass; → ``cond()``."""
    import time

    import rclpy
    end = time.monotonic() + seconds
    while time.monotonic() < end and not cond():
        rclpy.spin_once(node, timeout_sec=0.01)
    return cond()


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


@pytest.fixture(scope="session")
def paper_aircraft():
    from evtol_planner.config import PAPER_CODE_CONFIG, load_aircraft
    return load_aircraft(PAPER_CODE_CONFIG)


@pytest.fixture(scope="session")
def default_aircraft():
    from evtol_planner.config import load_aircraft
    return load_aircraft()
