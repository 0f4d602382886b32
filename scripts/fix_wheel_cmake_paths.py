"""Point the ROS wheels' exported CMake targets at this interpreter's include directories.

The `ros-jazzy-*` wheels were built under /opt/python/cp311-cp311 and their exported targets
name that machine's Python and numpy include directories, so CMake stops with "includes
non-existent path". Rewriting the two prefixes inside the venv fixes every target that
rosidl's Python generator imports (../shared/docs/environment.md, pitfall 2).

Usage: python fix_wheel_cmake_paths.py VENV
"""

import pathlib
import sys
import sysconfig

import numpy

BUILD_MACHINE_PREFIXES = {
    "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include": numpy.get_include(),
    "/opt/python/cp311-cp311/include/python3.11": sysconfig.get_paths()["include"],
}


def fix_cmake_file(path: pathlib.Path) -> bool:
    text = path.read_text()
    fixed = text
    for stale, actual in BUILD_MACHINE_PREFIXES.items():
        fixed = fixed.replace(stale, actual)
    if fixed == text:
        return False
    path.write_text(fixed)
    return True


def main(venv: str) -> None:
    share = pathlib.Path(venv) / "share"
    changed = sum(fix_cmake_file(path) for path in share.rglob("*.cmake"))
    print(f"[setup] rewrote build-machine include paths in {changed} CMake files", file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1])
