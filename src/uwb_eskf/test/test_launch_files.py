"""The Pi's launch files (launch/*.launch.py), checked without `launch`, which is not
installable here: they are read with `ast`, and everything they name is looked up in the
install space and in the nodes' own parameter declarations.

What `ros2 launch` would only find out on the Pi: a package or executable that is not
installed, a params file that is missing or has no section for the node, a parameter the node
does not declare (the node refuses to start), a launch argument used but never declared, an
argument passed to an included file that it does not declare. Each check returns its
problems, so the tests at the end can show that a broken launch file is caught.
"""

from __future__ import annotations

import ast
import importlib
import importlib.metadata
import os
import pathlib
import sys
from dataclasses import dataclass

import pytest
from ament_index_python.packages import PackageNotFoundError, get_package_prefix, get_package_share_directory
from catkin_pkg.package import parse_package

from uwb_common.core.errors import ConfigurationError
from uwb_common.core.yaml_files import read_node_parameters
from uwb_common.ros.parameters import undeclared_parameters
from uwb_common.testing import executable_path

PACKAGE = "uwb_eskf"
PACKAGE_DIR = pathlib.Path(__file__).resolve().parents[1]
LAUNCH_FILES = sorted((PACKAGE_DIR / "launch").glob("*.launch.py"))
HANDHELD = PACKAGE_DIR / "launch" / "handheld.launch.py"
MULTI_AGENT = PACKAGE_DIR / "launch" / "multi_agent.launch.py"
NODE_ACTIONS = ("Node", "LifecycleNode")


class UnresolvableError(Exception):
    """An expression whose value needs a running launch, or names something that does not exist."""


@dataclass
class NodeAction:
    where: str
    package: str | None  # None: not a literal
    executable: str | None
    name: str | None
    call: ast.Call


@dataclass
class Include:
    where: str
    source: ast.expr
    argument_names: list[str]
    argument_values: dict[str, ast.expr]


def callee(call: ast.Call) -> str:
    """`Node` for Node(...), launch_ros.actions.Node(...); `join` for os.path.join(...)."""
    function = call.func
    return function.id if isinstance(function, ast.Name) else function.attr if isinstance(
        function, ast.Attribute) else ""


def keyword(call: ast.Call, name: str, position: int | None = None) -> ast.expr | None:
    for item in call.keywords:
        if item.arg == name:
            return item.value
    return call.args[position] if position is not None and position < len(call.args) else None


def literal_string(expr: ast.expr | None) -> str | None:
    return expr.value if isinstance(expr, ast.Constant) and isinstance(expr.value, str) else None


def flattened(parameters: dict, prefix: str = "") -> list[str]:
    """Parameter names as rcl sees a nested mapping: `qos_overrides./imu.subscription.depth`."""
    names = []
    for key, value in parameters.items():
        name = f"{prefix}{key}"
        names += flattened(value, f"{name}.") if isinstance(value, dict) else [name]
    return names


def literal_names(mapping: ast.Dict, prefix: str = "") -> list[str]:
    """flattened() of a dictionary written in a launch file; a key that is not a literal string
    is returned as `<key>`, which no node declares."""
    names = []
    for key, value in zip(mapping.keys, mapping.values, strict=True):
        written = "**" if key is None else ast.unparse(key)  # None: a **mapping spread into the dict
        name = prefix + (literal_string(key) or f"<{written}>")
        names += literal_names(value, f"{name}.") if isinstance(value, ast.Dict) else [name]
    return names


class LaunchFile:
    def __init__(self, path: pathlib.Path) -> None:
        self.path = path
        self.tree = ast.parse(path.read_text(), filename=str(path))
        self.calls = [node for node in ast.walk(self.tree) if isinstance(node, ast.Call)]
        # Launch argument name -> its default (None: declared without one).
        self.arguments: dict[str, ast.expr | None] = {}
        for call in self.calls_to("DeclareLaunchArgument"):
            name = literal_string(keyword(call, "name", 0))
            if name is not None:
                self.arguments[name] = keyword(call, "default_value", 1)
        # Variables, so that `share = FindPackageShare(...)` and later `share` resolve alike;
        # a name bound twice is ambiguous without running the file.
        self.assignments: dict[str, list[ast.expr]] = {}
        for node in ast.walk(self.tree):
            if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
                self.assignments.setdefault(node.targets[0].id, []).append(node.value)

    def where(self, node: ast.AST) -> str:
        return f"{self.path.name}:{node.lineno}"

    def calls_to(self, *names: str) -> list[ast.Call]:
        return [call for call in self.calls if callee(call) in names]

    def assigned(self, name: ast.Name) -> ast.expr:
        values = self.assignments.get(name.id, [])
        if len(values) != 1:
            raise UnresolvableError(f"{self.where(name)}: `{name.id}` is bound {len(values)} times: "
                                    "which value is unknown")
        return values[0]

    def followed(self, expr: ast.expr) -> ast.expr:
        """`expr` with variables replaced by what they are bound to."""
        return self.followed(self.assigned(expr)) if isinstance(expr, ast.Name) else expr

    def resolve(self, expr: ast.expr) -> str:
        """The string `expr` becomes at launch: literals, variables, launch arguments' defaults,
        package share directories and path joins; anything else is UnresolvableError."""
        if literal_string(expr) is not None:
            return literal_string(expr)
        if isinstance(expr, ast.Name):
            return self.resolve(self.assigned(expr))
        if isinstance(expr, ast.Call):
            name = callee(expr)
            if name in ("FindPackageShare", "get_package_share_directory") and len(expr.args) == 1:
                package = self.resolve(expr.args[0])
                try:
                    return get_package_share_directory(package)
                except PackageNotFoundError:
                    raise UnresolvableError(f"{self.where(expr)}: package '{package}' is not installed") from None
            if name == "PathJoinSubstitution" and len(expr.args) == 1 and isinstance(expr.args[0], ast.List):
                return os.path.join(*(self.resolve(part) for part in expr.args[0].elts))
            if name == "join" and expr.args:
                return os.path.join(*(self.resolve(part) for part in expr.args))
            if name in ("ParameterFile", "PythonLaunchDescriptionSource") and expr.args:
                return self.resolve(expr.args[0])
            if name == "LaunchConfiguration" and len(expr.args) == 1:
                argument = self.resolve(expr.args[0])
                if argument not in self.arguments:
                    raise UnresolvableError(f"{self.where(expr)}: launch argument '{argument}' "
                                            "is used but not declared")
                if self.arguments[argument] is None:
                    raise UnresolvableError(f"{self.where(expr)}: launch argument '{argument}' has no default")
                return self.resolve(self.arguments[argument])
        raise UnresolvableError(f"{self.where(expr)}: cannot tell the value of `{ast.unparse(expr)}` without launch")

    def nodes(self) -> list[NodeAction]:
        return [NodeAction(self.where(call), literal_string(keyword(call, "package")),
                           literal_string(keyword(call, "executable")), literal_string(keyword(call, "name")), call)
                for call in self.calls_to(*NODE_ACTIONS)]

    def includes(self) -> list[Include]:
        includes = []
        for call in self.calls_to("IncludeLaunchDescription"):
            arguments = keyword(call, "launch_arguments", 1)
            # {...}.items() or a list of (name, value) pairs
            if (isinstance(arguments, ast.Call) and callee(arguments) == "items"
                    and isinstance(arguments.func, ast.Attribute)):
                arguments = arguments.func.value
            pairs = []
            if isinstance(arguments, ast.Dict):
                pairs = list(zip(arguments.keys, arguments.values, strict=True))
            elif isinstance(arguments, (ast.List, ast.Tuple)):
                pairs = [tuple(item.elts) for item in arguments.elts if isinstance(item, ast.Tuple)]
            names = [literal_string(name) or f"<{ast.unparse(name) if name else '**'}>" for name, _ in pairs]
            includes.append(Include(self.where(call), keyword(call, "launch_description_source", 0), names,
                                    {name: value for name, (_, value) in zip(names, pairs, strict=True)}))
        return includes

    def node_parameters(self, node: NodeAction) -> tuple[list[str], list[str]]:
        """The names of every parameter the node is given (its params files' sections for its
        name, and the launch file's dictionaries), and the problems met finding them."""
        names, problems = [], []
        parameters = keyword(node.call, "parameters")
        if isinstance(parameters, ast.Name):
            parameters = self.assigned(parameters)
        for entry in parameters.elts if isinstance(parameters, (ast.List, ast.Tuple)) else []:
            if isinstance(entry, ast.Dict):
                names += literal_names(entry)
                continue
            try:
                params_file = pathlib.Path(self.resolve(entry))
            except UnresolvableError as error:
                problems.append(str(error))
                continue
            if not params_file.is_file():
                problems.append(f"{self.where(entry)}: params file {params_file} is not installed")
                continue
            try:
                names += flattened(read_node_parameters(params_file, node.name))
            except ConfigurationError as error:  # no section applies to the node: it would run on defaults
                problems.append(f"{self.where(entry)}: {error}")
        if parameters is not None and not isinstance(parameters, (ast.List, ast.Tuple)):
            problems.append(f"{self.where(parameters)}: parameters=`{ast.unparse(parameters)}` is not a list")
        return names, problems


def declared_parameter_specs(package: str, executable: str):
    """The ParameterSpecs the executable's node declares: PARAMETERS of the module behind its
    console script (each node module passes exactly that to declare_parameters)."""
    scripts = [entry for entry in importlib.metadata.distribution(package).entry_points
               if entry.group == "console_scripts" and entry.name == executable]
    if not scripts:
        raise LookupError(f"{package} has no console script '{executable}'")
    program = scripts[0].load()  # a uwb_common.executable.Program
    module = importlib.import_module(program.module)
    if not hasattr(module, "PARAMETERS"):
        raise LookupError(f"{program.module} (behind {package} {executable}) has no PARAMETERS")
    return module.PARAMETERS


def node_problems(launch_file: LaunchFile) -> list[str]:
    problems = []
    for node in launch_file.nodes():
        if None in (node.package, node.executable, node.name):
            problems.append(f"{node.where}: package, executable and name must be literal strings (the name picks "
                            "the params-file section)")
            continue
        try:
            get_package_prefix(node.package)
            executable_path(node.package, node.executable)
            specs = declared_parameter_specs(node.package, node.executable)
        except (PackageNotFoundError, FileNotFoundError, LookupError) as error:
            problems.append(f"{node.where}: {error}")
            continue
        names, parameter_problems = launch_file.node_parameters(node)
        problems += parameter_problems
        unknown = undeclared_parameters(names, specs)
        if unknown:
            problems.append(f"{node.where}: {node.package} {node.executable} does not declare {', '.join(unknown)}")
    return problems


def launch_configuration_problems(launch_file: LaunchFile) -> list[str]:
    """Launch stops at a LaunchConfiguration nobody declared (and none given on the command line)."""
    problems = []
    for call in launch_file.calls_to("LaunchConfiguration"):
        name = literal_string(keyword(call, "variable_name", 0))
        if name is None:
            problems.append(f"{launch_file.where(call)}: `{ast.unparse(call)}` names no literal argument")
        elif name not in launch_file.arguments and keyword(call, "default", 1) is None:
            problems.append(f"{launch_file.where(call)}: launch argument '{name}' is used but not declared")
    return problems


def include_problems(launch_file: LaunchFile) -> list[str]:
    problems = []
    for include in launch_file.includes():
        try:
            included_path = pathlib.Path(launch_file.resolve(include.source))
        except UnresolvableError as error:
            problems.append(str(error))
            continue
        if not included_path.is_file():
            problems.append(f"{include.where}: included launch file {included_path} is not installed")
            continue
        declared = LaunchFile(included_path).arguments
        undeclared = [name for name in include.argument_names if name not in declared]
        if undeclared:
            problems.append(f"{include.where}: {included_path.name} declares no argument {', '.join(undeclared)}")
    return problems


def all_problems(launch_file: LaunchFile) -> list[str]:
    """Every problem once (an undeclared argument used for a params file is found by two checks)."""
    return list(dict.fromkeys(node_problems(launch_file) + launch_configuration_problems(launch_file)
                              + include_problems(launch_file)))


def remapping_targets(launch_file: LaunchFile, node: NodeAction) -> dict[str, str]:
    remappings = keyword(node.call, "remappings")
    return {launch_file.resolve(source): launch_file.resolve(target)
            for source, target in (item.elts for item in (remappings.elts if remappings else []))}


def exec_depends(package_dir: pathlib.Path) -> set[str]:
    return {dependency.name for dependency in parse_package(package_dir / "package.xml").exec_depends}


def load_functions(path: pathlib.Path, *names: str) -> dict:
    """Plain helpers of a launch file, compiled alone: the file itself imports `launch`."""
    tree = ast.parse(path.read_text(), filename=str(path))
    module = ast.Module([node for node in tree.body if isinstance(node, ast.FunctionDef) and node.name in names], [])
    namespace: dict = {}
    exec(compile(module, str(path), "exec"), namespace)
    return {name: namespace[name] for name in names}


def test_the_pi_has_a_handheld_and_a_multi_agent_launch_file():
    assert {HANDHELD, MULTI_AGENT} <= set(LAUNCH_FILES)


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda path: path.name)
def test_launch_file_compiles(path):
    compile(path.read_text(), str(path), "exec")
    assert "generate_launch_description" in {node.name for node in ast.parse(path.read_text()).body
                                             if isinstance(node, ast.FunctionDef)}


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda path: path.name)
def test_launch_file_is_installed_where_ros2_launch_looks(path):
    installed = pathlib.Path(get_package_share_directory(PACKAGE)) / "launch" / path.name
    assert installed.is_file(), f"{installed} missing: is launch/ in setup.py's data_files, and was it rebuilt?"
    assert installed.read_text() == path.read_text()


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda path: path.name)
def test_every_package_executable_params_file_and_parameter_named_exists(path):
    launch_file = LaunchFile(path)
    assert launch_file.nodes() or launch_file.includes(), "starts nothing"
    assert all_problems(launch_file) == []


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda path: path.name)
def test_what_a_launch_file_needs_is_an_exec_depend_so_rosdep_installs_it(path):
    launch_file = LaunchFile(path)
    imported = {alias.name.split(".")[0] for node in ast.walk(launch_file.tree) if isinstance(node, ast.Import)
                for alias in node.names}
    imported |= {node.module.split(".")[0] for node in ast.walk(launch_file.tree)
                 if isinstance(node, ast.ImportFrom) and node.module}
    started = {node.package for node in launch_file.nodes()}
    shares = {launch_file.resolve(call.args[0]) for call in launch_file.calls_to("FindPackageShare")}
    needed = (imported - sys.stdlib_module_names) | started | shares
    assert needed - exec_depends(PACKAGE_DIR) - {PACKAGE} == set()


def test_handheld_starts_driver_eskf_and_anchor_publisher_in_the_namespace_argument():
    launch_file = LaunchFile(HANDHELD)
    nodes = launch_file.nodes()
    assert sorted((node.package, node.executable) for node in nodes) == [
        ("lps_driver", "lps_driver_node"), ("uwb_common", "anchor_publisher"), ("uwb_eskf", "eskf_node")]
    # Relative topics (tdoa, imu, anchors, odometry, ...) then follow the namespace.
    assert {ast.unparse(launch_file.followed(keyword(node.call, "namespace"))) for node in nodes} == {
        "LaunchConfiguration('namespace')"}
    by_executable = {node.executable: node for node in nodes}
    assert (remapping_targets(launch_file, by_executable["eskf_node"])
            == remapping_targets(launch_file, by_executable["anchor_publisher"]) == {"anchors": "anchors"})


def test_handheld_defaults_to_the_usb_sniffer_and_the_anchor_publisher():
    arguments = LaunchFile(HANDHELD).arguments
    assert {name: literal_string(arguments[name]) for name in ("namespace", "port", "anchors_file",
                                                                "use_anchor_publisher", "anchors_topic")} == {
        "namespace": "", "port": "/dev/ttyACM0", "anchors_file": "", "use_anchor_publisher": "true",
        "anchors_topic": "anchors"}


def test_multi_agent_includes_one_handheld_per_agent_all_sharing_one_anchor_publisher():
    launch_file = LaunchFile(MULTI_AGENT)
    (include,) = launch_file.includes()
    assert pathlib.Path(launch_file.resolve(include.source)).name == HANDHELD.name
    assert launch_file.resolve(include.argument_values["use_anchor_publisher"]) == "false"
    (publisher,) = launch_file.nodes()
    assert publisher.executable == "anchor_publisher"
    shared_topic = remapping_targets(launch_file, publisher)["anchors"]
    assert shared_topic.startswith("/"), "a relative topic would land in no agent's namespace but the root's"
    assert launch_file.resolve(include.argument_values["anchors_topic"]) == shared_topic


def test_multi_agent_numbers_agents_and_their_ports_from_zero():
    helpers = load_functions(MULTI_AGENT, "agent_namespaces", "agent_port")
    assert helpers["agent_namespaces"]("5") == [f"agent_{index}" for index in range(5)]
    assert helpers["agent_port"]("/tmp/ttyLPS_{index}", 3, 5) == "/tmp/ttyLPS_3"
    assert helpers["agent_port"]("/dev/ttyACM0", 0, 1) == "/dev/ttyACM0"


@pytest.mark.parametrize("agents", ["0", "-1", "two", ""])
def test_multi_agent_refuses_an_agent_count_that_is_not_positive(agents):
    agent_namespaces = load_functions(MULTI_AGENT, "agent_namespaces")["agent_namespaces"]
    with pytest.raises(ValueError, match="expected a number of agents"):
        agent_namespaces(agents)


def test_multi_agent_refuses_one_port_for_several_agents():
    agent_port = load_functions(MULTI_AGENT, "agent_port")["agent_port"]
    with pytest.raises(ValueError, match=r"no \{index\}: 2 drivers would share one port"):
        agent_port("/dev/ttyACM0", 0, 2)


# ---- the checks catch what would break on the Pi -----------------------------------------------

LAUNCH_HEADER = """
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare
"""


def problems_of(tmp_path, body: str) -> list[str]:
    path = tmp_path / "broken.launch.py"
    path.write_text(f"{LAUNCH_HEADER}\ndef generate_launch_description():\n    return LaunchDescription([{body}])\n")
    return all_problems(LaunchFile(path))


DRIVER = 'package="lps_driver", executable="lps_driver_node", name="lps_driver_node"'
DRIVER_PARAMS = 'PathJoinSubstitution([FindPackageShare("lps_driver"), "config", "lps_driver.yaml"])'


def test_a_correct_launch_file_has_no_problems(tmp_path):
    assert problems_of(tmp_path, f'Node({DRIVER}, parameters=[{DRIVER_PARAMS}, {{"port": "/dev/ttyACM1"}}])') == []


def test_a_parameter_the_node_does_not_declare_is_caught(tmp_path):
    assert problems_of(tmp_path, f'Node({DRIVER}, parameters=[{{"baud_rate": 115200}}])') == [
        "broken.launch.py:10: lps_driver lps_driver_node does not declare baud_rate"]


def test_a_params_file_entry_the_node_does_not_declare_is_caught(tmp_path):
    # The ESKF's parameter in the driver's section: a copy-paste between params files.
    params_file = tmp_path / "driver.yaml"
    params_file.write_text("/**/lps_driver_node:\n  ros__parameters:\n    port: /dev/ttyACM0\n    tdoa_std_m: 0.1\n")
    problems = problems_of(tmp_path, f'Node({DRIVER}, parameters=["{params_file}"])')
    assert problems == ["broken.launch.py:10: lps_driver lps_driver_node does not declare tdoa_std_m"]


def test_a_params_file_without_a_section_for_the_node_is_caught(tmp_path):
    eskf_params = 'PathJoinSubstitution([FindPackageShare("uwb_eskf"), "config", "eskf.yaml"])'
    (problem,) = problems_of(tmp_path, f'Node({DRIVER}, parameters=[{eskf_params}])')
    assert "eskf.yaml: no section for node 'lps_driver_node'" in problem


def test_a_renamed_node_whose_params_file_section_no_longer_applies_is_caught(tmp_path):
    (problem,) = problems_of(tmp_path, 'Node(package="lps_driver", executable="lps_driver_node", name="driver", '
                                       f'parameters=[{DRIVER_PARAMS}])')
    assert "no section for node 'driver'" in problem


@pytest.mark.parametrize(("node", "expected"), [
    ('package="lps_drivers", executable="lps_driver_node", name="n"', "lps_drivers"),
    ('package="lps_driver", executable="lps_driver", name="n"', "no installed executable 'lps_driver'"),
    ('package="lps_driver", executable="lps_driver_node"', "must be literal strings"),
])
def test_a_package_or_executable_not_installed_or_an_unnamed_node_is_caught(tmp_path, node, expected):
    (problem,) = problems_of(tmp_path, f"Node({node})")
    assert expected in problem


def test_a_params_file_not_installed_is_caught(tmp_path):
    missing = 'PathJoinSubstitution([FindPackageShare("lps_driver"), "config", "driver.yaml"])'
    (problem,) = problems_of(tmp_path, f"Node({DRIVER}, parameters=[{missing}])")
    assert "lps_driver/config/driver.yaml is not installed" in problem


def test_a_launch_argument_used_but_not_declared_is_caught(tmp_path):
    problems = problems_of(tmp_path, f'Node({DRIVER}, parameters=[LaunchConfiguration("driver_params")])')
    assert problems == ["broken.launch.py:10: launch argument 'driver_params' is used but not declared"]


def test_an_argument_the_included_file_does_not_declare_is_caught(tmp_path):
    handheld = 'PathJoinSubstitution([FindPackageShare("uwb_eskf"), "launch", "handheld.launch.py"])'
    (problem,) = problems_of(tmp_path, f"IncludeLaunchDescription(PythonLaunchDescriptionSource({handheld}), "
                                       'launch_arguments={"namespace": "a", "serial_port": "/dev/ttyACM1"}.items())')
    assert problem == "broken.launch.py:10: handheld.launch.py declares no argument serial_port"


def test_a_value_only_a_running_launch_could_tell_is_reported_not_skipped(tmp_path):
    (problem,) = problems_of(tmp_path, f'Node({DRIVER}, parameters=[str(1) + ".yaml"])')
    assert "cannot tell the value of `str(1) + '.yaml'`" in problem
