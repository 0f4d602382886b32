"""Resolve file parameters: plain paths or package://<package>/<path in its share dir>."""

from __future__ import annotations

import pathlib

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

from uwb_common.core.errors import ConfigurationError

PACKAGE_SCHEME = "package://"


def resolve_path(value: str) -> pathlib.Path:
    """Turn a file parameter into a path; unknown packages raise ConfigurationError."""
    if not value.startswith(PACKAGE_SCHEME):
        return pathlib.Path(value).expanduser()
    package, _, relative = value[len(PACKAGE_SCHEME):].partition("/")
    try:
        share = get_package_share_directory(package)
    except PackageNotFoundError:
        raise ConfigurationError(f"{value}: package '{package}' is not installed") from None
    except ValueError:  # ament_index's refusal of a malformed name such as '' (package:///x)
        raise ConfigurationError(f"{value}: '{package}' is not a package name; expected "
                                 f"{PACKAGE_SCHEME}<package>/<path>") from None
    return pathlib.Path(share) / relative
