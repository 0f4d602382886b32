"""N agents on one machine, each a handheld.launch.py (driver + ESKF) in its own namespace
agent_0 .. agent_<N-1>, and one anchor_publisher in the root namespace that all of them share.

    ros2 launch uwb_bringup multi_agent.launch.py agents:=5 [port_pattern:=/tmp/ttyLPS_{index}]
        [anchors_file:=...] [use_anchor_publisher:=false]
        [driver_params_file:=...] [eskf_params_file:=...] [anchor_publisher_params_file:=...]

Agent i's driver opens port_pattern with {index} replaced by i (real sniffers on
/dev/ttyACM<i>, or emulated ones on pseudo-terminals). test/test_ros2_stops.py launches it.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, GroupAction, IncludeLaunchDescription, OpaqueFunction
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare
from uwb_bringup.core.agents import agent_namespaces, agent_port
from uwb_bringup.launch_arguments import anchor_publisher_wanted, anchors_arguments, params_file_arguments

SHARED_ANCHORS_TOPIC = "/anchors"


def launch_agents(context):
    # The number of agents is known only when the launch runs, hence an OpaqueFunction.
    namespaces = agent_namespaces(LaunchConfiguration("agents").perform(context))
    port_pattern = LaunchConfiguration("port_pattern").perform(context)
    handheld = PathJoinSubstitution([FindPackageShare("uwb_bringup"), "launch", "handheld.launch.py"])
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
    return LaunchDescription([
        DeclareLaunchArgument("agents", default_value="2", description="Number of agents: agent_0 .. agent_<N-1>."),
        DeclareLaunchArgument("port_pattern", default_value="/dev/ttyACM{index}",
                              description="Serial device of agent i's LPS node; {index} becomes i."),
        *anchors_arguments(),
        *params_file_arguments("driver_params_file", "eskf_params_file", "anchor_publisher_params_file"),
        Node(package="uwb_common", executable="anchor_publisher", name="anchor_publisher",
             parameters=[LaunchConfiguration("anchor_publisher_params_file")],
             remappings=[("anchors", SHARED_ANCHORS_TOPIC)],
             condition=anchor_publisher_wanted(), output="screen"),
        OpaqueFunction(function=launch_agents),
    ])
