"""Every package follows the project's layout: valid manifests, ROS-free cores."""

import json
import pathlib
import subprocess
import sys

import pytest
from catkin_pkg.package import parse_package

SRC = pathlib.Path(__file__).resolve().parents[1] / "src"
PACKAGES = sorted(path.parent for path in SRC.glob("*/package.xml"))
PYTHON_PACKAGES = [path for path in PACKAGES if (path / "setup.py").exists()]
CORE_MODULES = [
    ".".join(source.relative_to(package).with_suffix("").parts)
    for package in PYTHON_PACKAGES for source in sorted((package / package.name / "core").rglob("*.py"))
]
# What a module that touches ROS loads: the client library, the middleware bindings, the
# ament index, or any generated message package.
LOADED_MODULES_OF = """
import importlib, json, sys
importlib.import_module(sys.argv[1])
print(json.dumps(sorted(sys.modules)))
"""


def is_ros_module(module: str) -> bool:
    top = module.split(".")[0]
    return (top.startswith(("rclpy", "rcl_interfaces", "rosidl", "rmw", "ament_index_python"))
            or top.endswith(("_msgs", "_srvs", "_interfaces")))


@pytest.mark.parametrize("package", PACKAGES, ids=lambda path: path.name)
def test_manifest_is_valid_format_3(package):
    manifest = parse_package(package / "package.xml")
    manifest.validate()
    assert manifest.package_format == 3
    assert manifest.name == package.name


@pytest.mark.parametrize("package", PYTHON_PACKAGES, ids=lambda path: path.name)
def test_scripts_install_where_ros2_run_looks(package):
    setup_cfg = (package / "setup.cfg").read_text()
    assert f"script_dir=$base/lib/{package.name}" in setup_cfg
    assert f"install_scripts=$base/lib/{package.name}" in setup_cfg
    assert (package / "resource" / package.name).exists()


@pytest.mark.parametrize("module", CORE_MODULES)
def test_core_module_loads_nothing_from_ros(module):
    """Imported alone in a fresh interpreter, a core module pulls in no ROS module, directly
    or through anything it imports."""
    loaded = json.loads(subprocess.run([sys.executable, "-c", LOADED_MODULES_OF, module], capture_output=True,
                                       text=True, check=True).stdout)
    assert module in loaded
    assert not [name for name in loaded if is_ros_module(name)], f"{module} loads ROS modules"
