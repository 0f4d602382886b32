"""Every package follows the project's layout: valid manifests, ROS-free cores, and imports that
keep to the package boundaries (docs/architecture.md)."""

import ast
import json
import pathlib
import re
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


def library_sources(package: pathlib.Path) -> list[pathlib.Path]:
    """The package's Python modules (its tests excluded)."""
    return sorted((package / package.name).rglob("*.py"))


def imported_modules(source: pathlib.Path) -> set[str]:
    """Every module `source` imports, at its top or inside a function."""
    modules = set()
    for node in ast.walk(ast.parse(source.read_text())):
        if isinstance(node, ast.Import):
            modules.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            modules.add(node.module)
            modules.update(f"{node.module}.{alias.name}" for alias in node.names)
    return modules


def command_line_modules(package: pathlib.Path) -> set[str]:
    """The modules whose `main` a console script of the package runs (its executables.py)."""
    executables = package / package.name / "executables.py"
    return set(re.findall(r'Program\("([\w.]+):\w+"\)', executables.read_text())) if executables.exists() else set()


PROJECT_PACKAGES = {package.name for package in PACKAGES}


@pytest.mark.parametrize("package", PYTHON_PACKAGES, ids=lambda path: path.name)
def test_a_package_imports_only_the_project_packages_its_manifest_names(package):
    declared = {dependency.name for dependency in parse_package(package / "package.xml").exec_depends}
    undeclared = {
        f"{source.relative_to(SRC)} imports {module}"
        for source in library_sources(package) for module in imported_modules(source)
        if (top := module.split(".")[0]) in PROJECT_PACKAGES and top != package.name and top not in declared
    }
    assert not undeclared


@pytest.mark.parametrize("package", PYTHON_PACKAGES, ids=lambda path: path.name)
def test_no_package_imports_a_command_line_module_of_another(package):
    """What a second program needs from a command line lives in a library module of its package."""
    others = set().union(*(command_line_modules(other) for other in PYTHON_PACKAGES if other != package))
    importing = {f"{source.relative_to(SRC)} imports {module}"
                 for source in library_sources(package) for module in imported_modules(source) & others}
    assert not importing


def test_the_bag_package_stands_below_the_filter_and_the_evaluation():
    """uwb_bag reads and writes bags for every package; it knows nothing of what they estimate."""
    bag_package = SRC / "uwb_bag"
    above = {"uwb_eskf", "uwb_evaluation", "uwb_placement", "lps_driver", "uwb_bringup"}
    reaching_up = {f"{source.relative_to(SRC)} imports {module}" for source in library_sources(bag_package)
                   for module in imported_modules(source) if module.split(".")[0] in above}
    assert not reaching_up


def test_only_the_bag_package_opens_bags_with_rosbags_or_mcap():
    """Other packages read and write bags through uwb_bag (one reader, one typestore, one recovery)."""
    opening = {f"{source.relative_to(SRC)} imports {module}"
               for package in PYTHON_PACKAGES if package.name != "uwb_bag"
               for source in library_sources(package) for module in imported_modules(source)
               if module.split(".")[0] in ("rosbags", "mcap")}
    assert not opening
