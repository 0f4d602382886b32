"""The anchor-placement service for a path planner or an operator: placement_node serving
`evaluate_placement` and the `optimize_placement` action, publishing each result for RViz.

    ros2 launch uwb_bringup placement.launch.py [namespace:=planning] [placement_params_file:=...]

test/test_ros2_placement.py launches it and calls both through the `ros2` command.
"""

from launch import LaunchDescription
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from uwb_bringup.launch_arguments import namespace_argument, params_file_arguments


def generate_launch_description():
    return LaunchDescription([
        namespace_argument(),
        *params_file_arguments("placement_params_file"),
        Node(package="uwb_placement", executable="placement_node", name="placement_node",
             namespace=LaunchConfiguration("namespace"),
             parameters=[LaunchConfiguration("placement_params_file")], output="screen"),
    ])
