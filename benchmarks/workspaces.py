"""Another checkout of this project as a baseline: a speed change measured side by side with
the code it replaces, on the same machine at the same time (`--baseline WORKSPACE` of
`eskf_replay.py` and `eskf_live.py`).

A workspace is a checkout that has been set up (its `env.sh` sourced once). Its processes run
in the environment its own `env.sh` gives, with nothing of this workspace's paths, and read
its own copies of this workspace's config files (a baseline may not know a newer parameter).
"""

from __future__ import annotations

import os
import pathlib
import subprocess

from uwb_common.core.yaml_files import read_node_parameters

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
# What a run chooses for every process it starts, baseline or not: its own ROS domain, DDS on loopback.
_SHARED_VARIABLES = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "FASTRTPS_DEFAULT_PROFILES_FILE")


class Workspace:
    def __init__(self, root: pathlib.Path) -> None:
        self.root = root.resolve()
        path = os.pathsep.join(entry for entry in os.environ["PATH"].split(os.pathsep)
                               if not entry.startswith(str(REPO_ROOT)))
        shell = subprocess.run(["bash", "-c", "source env.sh >/dev/null 2>&1 && env -0"], cwd=self.root,
                               env={"HOME": os.environ["HOME"], "PATH": path}, capture_output=True)
        if shell.returncode != 0 or not (self.root / "install").is_dir():
            raise SystemExit(f"--baseline {root}: not a set-up checkout of this project (source its env.sh first)")
        self._environment = dict(item.split("=", 1) for item in shell.stdout.decode().split("\0") if "=" in item)

    def environment(self) -> dict[str, str]:
        """Its env.sh's environment, with this run's ROS domain and DDS settings."""
        return {**self._environment, **{name: os.environ[name] for name in _SHARED_VARIABLES if name in os.environ}}

    def executable(self, package: str, name: str) -> pathlib.Path:
        path = self.root / "install" / package / "lib" / package / name
        if not path.is_file():
            raise SystemExit(f"--baseline {self.root}: no installed {package} {name} at {path}")
        return path

    def config(self, path: pathlib.Path) -> pathlib.Path:
        """Its copy of a file of this workspace (a path outside it is shared)."""
        path = path.resolve()
        return self.root / path.relative_to(REPO_ROOT) if path.is_relative_to(REPO_ROOT) else path

    def known_parameters(self, params_file: pathlib.Path, node_name: str, parameters: dict) -> dict:
        """Those of `parameters` that its copy of `params_file` gives `node_name` (the others,
        newer than the baseline, its node would refuse), and rclpy's own `qos_overrides`."""
        known = read_node_parameters(self.config(params_file), node_name)
        return {name: value for name, value in parameters.items() if name in known or name == "qos_overrides"}

    def described(self) -> dict:
        """Its path and commit, for the JSON."""
        commit = subprocess.run(["git", "-C", str(self.root), "rev-parse", "HEAD"], capture_output=True, text=True)
        return {"path": str(self.root), "commit": commit.stdout.strip() or None}
