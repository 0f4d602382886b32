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
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise error_type(f"{path}: not valid YAML: {error}") from None
