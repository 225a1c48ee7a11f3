import os
import random

import pytest

# every ROS test stays on loopback, on a domain of its own
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(150, 230)))


@pytest.fixture(scope="session")
def paper_aircraft():
    from evtol_planner.config import PAPER_CODE_CONFIG, load_aircraft
    return load_aircraft(PAPER_CODE_CONFIG)


@pytest.fixture(scope="session")
def default_aircraft():
    from evtol_planner.config import load_aircraft
    return load_aircraft()
