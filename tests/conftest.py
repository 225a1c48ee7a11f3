import itertools
import os

import pytest
from hypothesis import settings

# every ROS test stays on loopback, each on a ROS domain of its own, from a range that the demo
# (42), CI's default (77) and the benchmarks do not use
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
TEST_DOMAINS = range(100, 200)
_start = (os.getpid() * 37) % len(TEST_DOMAINS)      # another run at the same time starts elsewhere
_domains = itertools.cycle(list(TEST_DOMAINS[_start:]) + list(TEST_DOMAINS[:_start]))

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


@pytest.fixture(scope="session")
def paper_aircraft():
    from evtol_planner.config import PAPER_CODE_CONFIG, load_aircraft
    return load_aircraft(PAPER_CODE_CONFIG)


@pytest.fixture(scope="session")
def default_aircraft():
    from evtol_planner.config import load_aircraft
    return load_aircraft()


@pytest.fixture()
def node():
    """A plain rclpy node of the test's own, on the test's domain."""
    import rclpy
    rclpy.init()
    n = rclpy.create_node("test_peer")
    yield n
    n.destroy_node()
    rclpy.shutdown()
