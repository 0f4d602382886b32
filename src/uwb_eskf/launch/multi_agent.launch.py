"""N agents on one machine, each a handheld.launch.py (driver + ESKF) in its own namespace
agent_0 .. agent_<N-1>, and one anchor_publisher in the root namespace that all of them share.

    ros2 launch uwb_eskf multi_agent.launch.py agents:=5 [port_pattern:=/tmp/ttyLPS_{index}]
        [anchors_file:=...] [use_anchor_publisher:=false]
        [driver_params_file:=...] [eskf_params_file:=...] [anchor_publisher_params_file:=...]

Agent i's driver opens port_pattern with {index} replaced by i (real sniffers on
/dev/ttyACM<i>, or emulated ones on pseudo-terminals).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, GroupAction, IncludeLaunchDescription, OpaqueFunction
from launch.conditions import IfCondition
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import AndSubstitution, EqualsSubstitution, LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

SHARED_ANCHORS_TOPIC = "/anchors"


def agent_namespaces(agents: str) -> list[str]:
    """agent_0 .. agent_<N-1> for agents:=N; a mistyped count stops the launch naming it."""
    try:
        count = int(agents)
    except ValueError:
        raise ValueError(f"agents:={agents!r}: expected a number of agents (1 or more)") from None
    if count < 1:
        raise ValueError(f"agents:={count}: expected a number of agents (1 or more)")
    return [f"agent_{index}" for index in range(count)]


def agent_port(port_pattern: str, index: int, count: int) -> str:
    if count > 1 and "{index}" not in port_pattern:
        raise ValueError(f"port_pattern:={port_pattern!r} has no {{index}}: {count} drivers would share one port")
    return port_pattern.replace("{index}", str(index))


def launch_agents(context):
    # The number of agents is known only when the launch runs, hence an OpaqueFunction.
    namespaces = agent_namespaces(LaunchConfiguration("agents").perform(context))
    port_pattern = LaunchConfiguration("port_pattern").perform(context)
    handheld = PathJoinSubstitution([FindPackageShare("uwb_eskf"), "launch", "handheld.launch.py"])
    # Each agent in its own group, so one agent's arguments do not leak into the next.
    return [
        GroupAction([IncludeLaunchDescription(PythonLaunchDescriptionSource(handheld), launch_arguments={
            "namespace": namespace,
            "port": agent_port(port_pattern, index, len(namespaces)),
            "anchors_file": LaunchConfiguration("anchors_file"),
            # The shared publisher below serves every agent: none of their own.
            "use_anchor_publisher": "false",
            "anchors_topic": SHARED_ANCHORS_TOPIC,
            "driver_params_file": LaunchConfiguration("driver_params_file"),
            "eskf_params_file": LaunchConfiguration("eskf_params_file"),
        }.items())])
        for index, namespace in enumerate(namespaces)
    ]


def generate_launch_description():
    anchors_file = LaunchConfiguration("anchors_file")
    return LaunchDescription([
        DeclareLaunchArgument("agents", default_value="2", description="Number of agents: agent_0 .. agent_<N-1>."),
        DeclareLaunchArgument("port_pattern", default_value="/dev/ttyACM{index}",
                              description="Serial device of agent i's LPS node; {index} becomes i."),
        DeclareLaunchArgument("anchors_file", default_value="",
                              description="Anchor constellation for every driver and ESKF; empty: the shared "
                                          "anchor_publisher's, on /anchors."),
        DeclareLaunchArgument("use_anchor_publisher", default_value="true", choices=["true", "false"],
                              description="Start the shared anchor_publisher when anchors_file is empty; false "
                                          "when another node publishes /anchors."),
        DeclareLaunchArgument("driver_params_file",
                              default_value=PathJoinSubstitution([FindPackageShare("lps_driver"), "config",
                                                                  "lps_driver.yaml"]),
                              description="Params file of every lps_driver_node."),
        DeclareLaunchArgument("eskf_params_file",
                              default_value=PathJoinSubstitution([FindPackageShare("uwb_eskf"), "config",
                                                                  "eskf.yaml"]),
                              description="Params file of every eskf_node."),
        DeclareLaunchArgument("anchor_publisher_params_file",
                              default_value=PathJoinSubstitution([FindPackageShare("uwb_common"), "config",
                                                                  "anchor_publisher.yaml"]),
                              description="Params file of the shared anchor_publisher."),
        Node(package="uwb_common", executable="anchor_publisher", name="anchor_publisher",
             parameters=[LaunchConfiguration("anchor_publisher_params_file")],
             remappings=[("anchors", SHARED_ANCHORS_TOPIC)],
             condition=IfCondition(AndSubstitution(LaunchConfiguration("use_anchor_publisher"),
                                                   EqualsSubstitution(anchors_file, ""))),
             output="screen"),
        OpaqueFunction(function=launch_agents),
    ])
