"""One handheld tag on a Pi: lps_driver_node (LPS sniffer + LSM9DS1) feeding eskf_node, and the
anchor_publisher that gives the ESKF its constellation.

    ros2 launch uwb_bringup handheld.launch.py [namespace:=agent_0] [port:=/dev/ttyACM1]
        [anchors_file:=/path/anchors.yaml] [use_anchor_publisher:=false] [anchors_topic:=/anchors]
        [driver_params_file:=...] [eskf_params_file:=...] [anchor_publisher_params_file:=...]

Every topic is relative (`tdoa`, `imu`, `odometry`, `pose`, `innovations`, `anchors`), so a
namespace moves the whole chain. When the driver exits with an error (it cannot run) the
launch fails with its reason. test/test_ros2_stops.py launches it.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from uwb_bringup.launch_arguments import (
    anchor_publisher_wanted,
    anchors_arguments,
    namespace_argument,
    params_file_arguments,
)


def generate_launch_description():
    namespace = LaunchConfiguration("namespace")
    # Typed as strings: launch would otherwise read the value as YAML, and an empty
    # anchors_file would then be no value at all.
    anchors_file = ParameterValue(LaunchConfiguration("anchors_file"), value_type=str)
    # A lifecycle node, but it configures and activates itself (autostart in its params
    # file), so a plain Node suffices: no lifecycle manager needed.
    driver = Node(package="lps_driver", executable="lps_driver_node", name="lps_driver_node", namespace=namespace,
                  parameters=[LaunchConfiguration("driver_params_file"),
                              {"port": ParameterValue(LaunchConfiguration("port"), value_type=str),
                               "anchors_file": anchors_file}],
                  output="screen")
    return LaunchDescription([
        namespace_argument(),
        DeclareLaunchArgument("port", default_value="/dev/ttyACM0",
                              description="Serial device of the Loco Positioning node (sniffer)."),
        *anchors_arguments(),
        DeclareLaunchArgument("anchors_topic", default_value="anchors",
                              description="Where eskf_node reads the constellation; /anchors for one shared "
                                          "anchor_publisher outside the namespace."),
        *params_file_arguments("driver_params_file", "eskf_params_file", "anchor_publisher_params_file"),
        driver,
        # The driver exits only when it cannot run (a bad parameter, no IMU bus; an unplugged
        # sniffer it waits for): without it nothing feeds the ESKF, so the launch fails.
        RegisterEventHandler(OnProcessExit(target_action=driver, on_exit=_fail_when_the_driver_failed)),
        Node(package="uwb_eskf", executable="eskf_node", name="eskf_node", namespace=namespace,
             parameters=[LaunchConfiguration("eskf_params_file"), {"anchors_file": anchors_file}],
             remappings=[("anchors", LaunchConfiguration("anchors_topic"))],
             output="screen"),
        Node(package="uwb_common", executable="anchor_publisher", name="anchor_publisher", namespace=namespace,
             parameters=[LaunchConfiguration("anchor_publisher_params_file")],
             remappings=[("anchors", LaunchConfiguration("anchors_topic"))],
             condition=anchor_publisher_wanted(), output="screen"),
    ])


def _fail_when_the_driver_failed(event, _context):
    """An exception is how a launch fails: launch logs it, shuts everything down, exits 1."""
    if event.returncode != 0:
        raise RuntimeError(f"lps_driver_node exited with {event.returncode} (its reason above): "
                           "nothing feeds the ESKF, the handheld stops")
