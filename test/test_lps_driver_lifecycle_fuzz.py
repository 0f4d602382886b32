"""lps_driver_node's lifecycle services under malformed transitions (hypothesis): every
change_state request is answered within the timeout (success or not: the response carries no
reason), the node keeps running and answering get_state, and it configures and activates after.
Shutdown transitions are left out: a node finalized on request is the valid outcome, and it
then refuses every later transition. One node serves every example (module-scoped)."""

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState

from uwb_common.core.ros_environment import require_loopback
from uwb_common.processes import write_params_file
from uwb_common.testing import NodeProcess, RosProbe

ANSWER_TIMEOUT_S = 10.0
SHUTDOWN_IDS = {Transition.TRANSITION_UNCONFIGURED_SHUTDOWN, Transition.TRANSITION_INACTIVE_SHUTDOWN,
                Transition.TRANSITION_ACTIVE_SHUTDOWN}


@pytest.fixture(scope="module")
def driver(tmp_path_factory, config_dir):
    require_loopback()
    directory = tmp_path_factory.mktemp("lps_lifecycle_fuzz")
    # No device at the port (the link retries in the background) and no I2C bus: configuring
    # and activating still succeed, which is all the transitions need.
    parameters = write_params_file(directory / "params.yaml", {
        "port": str(directory / "no_device"), "imu_source": "none", "autostart": False})
    node = NodeProcess("lps_driver", "lps_driver_node", directory / "node.log",
                       params_files=[config_dir / "lps_driver.yaml", parameters])
    yield node
    node.stop()


@pytest.fixture(scope="module")
def clients(driver):
    probe = RosProbe()
    services = {ChangeState: probe.node.create_client(ChangeState, "/lps_driver_node/change_state"),
                GetState: probe.node.create_client(GetState, "/lps_driver_node/get_state")}
    for client in services.values():
        probe.spin_until(client.service_is_ready, 20.0, f"service {client.srv_name}")
    yield probe, services
    probe.close()


def call(clients, node, request):
    probe, services = clients
    future = services[ChangeState if isinstance(request, ChangeState.Request) else GetState].call_async(request)
    probe.spin_until(lambda: future.done() or node.returncode is not None, ANSWER_TIMEOUT_S, "the lifecycle response")
    assert node.returncode is None, f"lps_driver_node died ({node.returncode}):\n{node.output()[-3000:]}"
    return future.result()


def not_shutdown(transition: Transition) -> bool:
    return transition.id not in SHUTDOWN_IDS and transition.label.strip() != "shutdown"


LABELS = st.one_of(st.text(st.characters(exclude_categories=("Cs",)), max_size=20), st.sampled_from(
    ["", "configure", "activate", "deactivate", "cleanup", "destroy", "create", "transition_success",
     "transition_failure", "transition_error", "CONFIGURE", " configure", "unconfigured"]))
TRANSITIONS = st.builds(Transition, id=st.integers(0, 255), label=LABELS).filter(not_shutdown)


@settings(max_examples=40, deadline=None)
@given(TRANSITIONS)
@example(Transition(id=Transition.TRANSITION_CONFIGURE))
@example(Transition(id=Transition.TRANSITION_CONFIGURE))  # configure twice: not a transition of inactive
@example(Transition(id=99))
@example(Transition(id=Transition.TRANSITION_ON_CONFIGURE_SUCCESS))  # an internal transition, asked for
def test_malformed_transitions_are_answered_and_the_node_keeps_running(driver, clients, transition):
    call(clients, driver, ChangeState.Request(transition=transition))
    state = call(clients, driver, GetState.Request()).current_state
    assert state.id in (State.PRIMARY_STATE_UNCONFIGURED, State.PRIMARY_STATE_INACTIVE, State.PRIMARY_STATE_ACTIVE)


def test_the_node_configures_and_activates_after_the_malformed_transitions(driver, clients):
    steps = {State.PRIMARY_STATE_UNCONFIGURED: Transition.TRANSITION_CONFIGURE,
             State.PRIMARY_STATE_INACTIVE: Transition.TRANSITION_ACTIVATE}
    state = call(clients, driver, GetState.Request()).current_state.id
    while state in steps:
        assert call(clients, driver, ChangeState.Request(transition=Transition(id=steps[state]))).success
        state = call(clients, driver, GetState.Request()).current_state.id
    assert state == State.PRIMARY_STATE_ACTIVE
