"""The launch files are installed where `ros2 launch` looks, load there with the arguments the
README names, and need only what the manifest makes rosdep install. That they start what
they say is tested by running them (test/test_ros2_stops.py, test/test_ros2_placement.py)."""

import pathlib
import re
import subprocess
import sys

import pytest
from ament_index_python.packages import get_package_share_path
from catkin_pkg.package import parse_package

from uwb_common.testing import ros2_command

PACKAGE_DIR = pathlib.Path(__file__).resolve().parents[1]
LAUNCH_FILES = sorted((PACKAGE_DIR / "launch").glob("*.launch.py"))
ARGUMENTS = {
    "handheld.launch.py": ["namespace", "port", "anchors_file", "use_anchor_publisher", "anchors_topic",
                           "driver_params_file", "eskf_params_file", "anchor_publisher_params_file"],
    "multi_agent.launch.py": ["agents", "port_pattern", "anchors_file", "use_anchor_publisher",
                              "driver_params_file", "eskf_params_file", "anchor_publisher_params_file"],
    "placement.launch.py": ["namespace", "placement_params_file"],
}


def test_the_deployments_each_have_a_launch_file():
    assert [path.name for path in LAUNCH_FILES] == sorted(ARGUMENTS)


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda path: path.name)
def test_a_launch_file_is_installed_where_ros2_launch_looks(path):
    installed = get_package_share_path("uwb_bringup") / "launch" / path.name
    assert installed.is_file(), f"{installed} missing: is launch/ in setup.py's data_files, and was it rebuilt?"
    assert installed.read_text() == path.read_text()


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda path: path.name)
def test_ros2_launch_show_args_lists_the_arguments_the_readme_names(path):
    shown = subprocess.run([ros2_command(), "launch", "uwb_bringup", path.name, "--show-args"],
                           capture_output=True, text=True, timeout=60)
    assert shown.returncode == 0, shown.stderr
    assert re.findall(r"^    '(\w+)':", shown.stdout, re.MULTILINE) == ARGUMENTS[path.name]


def test_what_the_launch_files_need_is_an_exec_depend_so_rosdep_installs_it():
    sources = [*LAUNCH_FILES, *(PACKAGE_DIR / "uwb_bringup").rglob("*.py")]
    text = "\n".join(path.read_text() for path in sources)
    imported = set(re.findall(r"^(?:from|import) (\w+)", text, re.MULTILINE)) - sys.stdlib_module_names
    started = set(re.findall(r'package="(\w+)"', text)) | set(re.findall(r'FindPackageShare\("(\w+)"\)', text))
    depends = {dependency.name for dependency in parse_package(PACKAGE_DIR / "package.xml").exec_depends}
    assert started and (imported | started) - depends - {"uwb_bringup"} == set()
