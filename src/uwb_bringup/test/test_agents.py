"""multi_agent.launch.py's agents: namespaces and serial ports from its arguments."""

import pytest
from uwb_bringup.core.agents import agent_namespaces, agent_port


def test_agents_and_their_ports_are_numbered_from_zero():
    assert agent_namespaces("5") == [f"agent_{index}" for index in range(5)]
    assert agent_port("/tmp/ttyLPS_{index}", 3, 5) == "/tmp/ttyLPS_3"


def test_a_single_agent_may_have_a_port_without_an_index():
    assert agent_port("/dev/ttyACM0", 0, 1) == "/dev/ttyACM0"


@pytest.mark.parametrize("agents", ["0", "-1", "two", ""])
def test_an_agent_count_that_is_not_positive_is_refused_naming_it(agents):
    with pytest.raises(ValueError, match=f"agents:=.*{agents}.*: expected a number of agents"):
        agent_namespaces(agents)


def test_one_port_for_several_agents_is_refused():
    with pytest.raises(ValueError, match=r"no \{index\}: 2 drivers would share one port"):
        agent_port("/dev/ttyACM0", 0, 2)
