"""Read a YAML configuration file, turning I/O and syntax errors into ConfigurationErrors."""

from __future__ import annotations

import pathlib

import yaml

from uwb_common.core.errors import ConfigurationError


def read_yaml_file(
    path: str | pathlib.Path, kind: str, error_type: type[ConfigurationError] = ConfigurationError
) -> object:
    """The parsed document of `path`; `kind` names the file in errors ("anchor file", ...)."""
    try:
        text = pathlib.Path(path).read_text()
    except OSError as error:
        raise error_type(f"{path}: cannot read {kind}: {error.strerror}") from None
    except UnicodeDecodeError as error:  # a binary file (a bag, a picture) given by mistake
        raise error_type(f"{path}: cannot read {kind}: not UTF-8 text (byte {error.start})") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise error_type(f"{path}: not valid YAML: {_one_line(error)}") from None


def _one_line(error: yaml.YAMLError) -> str:
    """PyYAML's message without its multi-line excerpt of the file: errors are one line."""
    mark, problem = getattr(error, "problem_mark", None), getattr(error, "problem", None)
    if mark is not None and problem:
        return f"line {mark.line + 1}, column {mark.column + 1}: {problem}"
    return " ".join(str(error).split())


def node_section_key(node_name: str) -> str:
    """The params-file key the project writes: the node in any namespace (rcl's `/**` wildcard),
    so one file serves a node started under an agent's namespace too."""
    return f"/**/{node_name}"


def read_node_parameters(path: str | pathlib.Path, node_name: str) -> dict:
    """The `ros__parameters` a ROS params file gives a node named `node_name` in the root
    namespace: every section whose key matches it (`name`, `/name`, `/**/name`, `/**`), merged
    in file order as rcl merges them."""
    document = read_yaml_file(path, "parameters")
    if not isinstance(document, dict):
        raise ConfigurationError(f"{path}: expected '{node_section_key(node_name)}: ros__parameters: ...'")
    parameters: dict = {}
    for key, section in document.items():
        if not _key_matches(str(key), node_name):
            continue
        values = section.get("ros__parameters") if isinstance(section, dict) else None
        if not isinstance(values, dict):
            raise ConfigurationError(f"{path}: section '{key}' has no 'ros__parameters' mapping")
        parameters.update(values)
    if not parameters and not any(_key_matches(str(key), node_name) for key in document):
        raise ConfigurationError(f"{path}: no section for node '{node_name}'; expected "
                                 f"'{node_section_key(node_name)}: ros__parameters: ...', found {sorted(document)}")
    return parameters


def _key_matches(key: str, node_name: str) -> bool:
    *namespaces, name = key.strip("/").split("/")
    return name in (node_name, "*", "**") and all(part == "**" for part in namespaces)
