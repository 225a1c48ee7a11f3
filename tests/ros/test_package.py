"""The project as a ROS package in the venv (evtol_planner/ros/package.py, `make setup`): found
through ament_index_python as `ros2 run` and `ros2 param` would find it, its executables
under lib/evtol_planner, and parameter files in ros__parameters form that the nodes load
with --params-file and that state the nodes' own defaults."""
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from helpers import stop

pytestmark = pytest.mark.ros      # starts ROS nodes (the Makefile runs these alone)

VENV = Path(sys.executable).parent.parent


@pytest.fixture()
def ament(monkeypatch):
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(VENV))
    from ament_index_python.packages import get_package_prefix, get_package_share_directory
    return get_package_prefix, get_package_share_directory


def test_the_package_is_in_the_ament_index_with_its_executables(ament):
    from catkin_pkg.package import parse_package_string
    get_package_prefix, get_package_share_directory = ament
    assert Path(get_package_prefix("evtol_planner")).resolve() == VENV.resolve()
    share = Path(get_package_share_directory("evtol_planner"))
    package = parse_package_string((share / "package.xml").read_text())
    assert package.name == "evtol_planner"
    import tomllib
    pyproject = tomllib.loads((Path(__file__).resolve().parents[2] / "pyproject.toml").read_text())
    assert package.version == pyproject["project"]["version"]
    assert package.get_build_type() == "ament_python"
    assert {d.name for d in package.exec_depends} >= {"rclpy", "evtol_msgs"}
    lib = VENV / "lib" / "evtol_planner"
    for name in ("evtol-planner-node", "evtol-sim-node", "evtol-recorder", "evtol-planner"):
        exe = lib / name
        assert exe.exists() and os.access(exe, os.X_OK), exe
    out = subprocess.run([str(lib / "evtol-planner"), "--help"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "plan" in out.stdout


def _declared(node, target, names):
    """{name: value} of ``target``'s parameters, read through its parameter services."""
    import rclpy
    from rclpy.parameter_client import AsyncParameterClient
    client = AsyncParameterClient(node, target)
    assert client.wait_for_services(timeout_sec=60), f"{target} did not come up"
    listed = client.list_parameters()
    while not listed.done():
        rclpy.spin_once(node, timeout_sec=0.05)
    declared = set(listed.result().result.names)
    future = client.get_parameters(sorted(names))
    while not future.done():
        rclpy.spin_once(node, timeout_sec=0.05)
    from rclpy.parameter import parameter_value_to_python
    return declared, dict(zip(sorted(names), (parameter_value_to_python(v) for v in future.result().values)))


@pytest.mark.parametrize("node_name, exe, changed", [
    ("sim", "evtol-sim-node", ("physics_rate_hz", 150.0)),
    ("planner", "evtol-planner-node", ("replan_rate_hz", 2.5))])
def test_params_files_load_with_params_file_and_state_the_defaults(ament, tmp_path, node_name, exe, changed):
    """Each shipped parameter file names only declared parameters, at the node's defaults; a
    copy with one value changed, passed with --params-file, sets that value in the node."""
    import rclpy
    _, get_package_share_directory = ament
    shipped = Path(get_package_share_directory("evtol_planner")) / "params" / f"{node_name}.params.yaml"
    values = yaml.safe_load(shipped.read_text())[f"/**/{node_name}"]["ros__parameters"]
    edited = {f"/**/{node_name}": {"ros__parameters": {**values, changed[0]: changed[1]}}}
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump(edited))
    rclpy.init()
    node = rclpy.create_node("params_probe")
    procs = []
    try:
        for args in ([], ["--params-file", str(params)]):
            procs.append(subprocess.Popen([str(VENV / "lib" / "evtol_planner" / exe), "--ros-args",
                                           "-r", f"__ns:=/{'probe' if not args else 'edited'}", *args],
                                          stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT))
        declared, defaults = _declared(node, f"/probe/{node_name}", values)
        assert set(values) <= declared, set(values) - declared
        assert defaults == values                                  # the file states the defaults
        _, loaded = _declared(node, f"/edited/{node_name}", values)
        assert loaded == {**values, changed[0]: changed[1]}
    finally:
        node.destroy_node()
        rclpy.shutdown()
        for proc in procs:
            stop(proc, signal.SIGINT)
