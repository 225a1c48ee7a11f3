"""The ROS names (evtol_planner/ros/names.py): relative, found under any namespace, namespaces checked."""
import pytest

from evtol_planner.ros import names


def test_project_names_are_relative_but_diagnostics():
    for name in (names.PLAN_ACTION, names.PLAN_SERVICE, names.LATEST_PLAN, names.ROTOR_SETPOINTS,
                 names.EXECUTE_SERVICE, names.SIM_STATE, names.SIM_ROTORS, names.SIM_ODOM, names.SIM_DISTURBANCE,
                 names.SIM_RESET, names.SIM_SET_DISTURBANCE, names.PLAN_FEEDBACK):
        assert not name.startswith("/"), name
    assert names.DIAGNOSTICS == "/diagnostics"
    assert names.LATEST_PLAN != names.PLAN_SERVICE          # the latched topic and the service differ


@pytest.mark.parametrize("topic, base", [
    ("/sim/state", "sim/state"), ("/ac1/sim/state", "sim/state"),
    ("/fleet/ac2/planner/latest_plan", "planner/latest_plan"),
    ("/ac1/planner/plan_transition/_action/feedback", "planner/plan_transition/_action/feedback"),
    ("/diagnostics", "/diagnostics"), ("/other/topic", "/other/topic"),
    ("/ac1/xsim/state", "/ac1/xsim/state")])        # a name ends a topic only at a '/'
def test_base_name_of_a_recorded_topic(topic, base):
    assert names.base_name(topic) == base


@pytest.mark.parametrize("value", ["/", "/ac1", "/fleet/ac_2"])
def test_good_namespaces_pass(value):
    assert names.check_namespace(value) == value


@pytest.mark.parametrize("value", ["", "ac1", "/1ac", "/ac1/", "/a-b", "//ac1"])
def test_bad_namespaces_name_the_field(value):
    with pytest.raises(ValueError, match="field 'namespace'"):
        names.check_namespace(value)
