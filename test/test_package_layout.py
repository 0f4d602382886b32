"""Every package follows the project's layout: valid manifests, ROS-free cores."""

import ast
import pathlib

import pytest
from catkin_pkg.package import parse_package

SRC = pathlib.Path(__file__).resolve().parents[1] / "src"
PACKAGES = sorted(path.parent for path in SRC.glob("*/package.xml"))
PYTHON_PACKAGES = [path for path in PACKAGES if (path / "setup.py").exists()]
ROS_MODULE_PREFIXES = ("rclpy", "rcl_interfaces", "ament_index_python", "_msgs")


def imported_modules(source: pathlib.Path) -> set[str]:
    tree = ast.parse(source.read_text(), filename=str(source))
    modules = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            modules.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            modules.add(node.module)
    return modules


def is_ros_module(module: str) -> bool:
    top = module.split(".")[0]
    return top.startswith(ROS_MODULE_PREFIXES[:3]) or top.endswith(ROS_MODULE_PREFIXES[3])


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


@pytest.mark.parametrize("package", PYTHON_PACKAGES, ids=lambda path: path.name)
def test_core_imports_nothing_from_ros(package):
    offenders = {
        f"{source.relative_to(SRC)}: {module}"
        for source in (package / package.name / "core").rglob("*.py")
        for module in imported_modules(source)
        if is_ros_module(module)
    }
    assert not offenders, f"core modules must stay ROS-free: {sorted(offenders)}"
