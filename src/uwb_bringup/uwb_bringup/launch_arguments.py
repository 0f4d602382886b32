"""The launch arguments several launch files share, declared once: which params file each node
reads (the one its package installs from the workspace's config/ by default) and where the
anchors come from."""

from __future__ import annotations

from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import AndSubstitution, EqualsSubstitution, LaunchConfiguration, PathJoinSubstitution
from launch_ros.substitutions import FindPackageShare

# argument -> (package that installs the file, file in its share/<package>/config, node reading it)
PARAMS_FILES = {
    "driver_params_file": ("lps_driver", "lps_driver.yaml", "lps_driver_node"),
    "eskf_params_file": ("uwb_eskf", "eskf.yaml", "eskf_node"),
    "anchor_publisher_params_file": ("uwb_common", "anchor_publisher.yaml", "anchor_publisher"),
    "placement_params_file": ("uwb_placement", "placement.yaml", "placement_node"),
}


def params_file_arguments(*names: str) -> list[DeclareLaunchArgument]:
    """`driver_params_file:=...` and the like, each defaulting to its package's installed file."""
    arguments = []
    for name in names:
        package, file_name, node = PARAMS_FILES[name]
        arguments.append(DeclareLaunchArgument(
            name, default_value=PathJoinSubstitution([FindPackageShare(package), "config", file_name]),
            description=f"Params file of {node} (default: {package}'s installed config/{file_name})."))
    return arguments


def namespace_argument() -> DeclareLaunchArgument:
    return DeclareLaunchArgument("namespace", default_value="",
                                 description="Namespace of every node and topic (e.g. agent_0); empty: the root.")


def anchors_arguments() -> list[DeclareLaunchArgument]:
    """`anchors_file` (read by the drivers and ESKFs) or else an anchor_publisher's topic."""
    return [
        DeclareLaunchArgument("anchors_file", default_value="",
                              description="Anchor constellation (a path or package://pkg/path) for the drivers "
                                          "and ESKFs; empty: the ESKFs take it from the anchor_publisher's topic."),
        DeclareLaunchArgument("use_anchor_publisher", default_value="true", choices=["true", "false"],
                              description="Start anchor_publisher when anchors_file is empty; false when "
                                          "another node publishes the anchors."),
    ]


def anchor_publisher_wanted() -> IfCondition:
    """With an anchors_file the ESKFs do not subscribe to the anchors topic: nothing to publish."""
    return IfCondition(AndSubstitution(LaunchConfiguration("use_anchor_publisher"),
                                       EqualsSubstitution(LaunchConfiguration("anchors_file"), "")))
