#!/usr/bin/env bash
# Make this checkout ready to run: a .venv with the pinned ROS 2 Jazzy wheels and the
# project's dependencies, the CMake include-path fix those wheels need, and a colcon build.
# Idempotent: each step is skipped when its inputs have not changed since it last succeeded.
# --test-browser (scripts/test.sh): also Debian's headless Chromium and its driver, which the
# report's browser test drives, when they are missing (apt-get, as root).
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
ros2_sources="$(cd "$root/.." && pwd)/shared/ros2/src"
ros2_tools="$root/.ros2_tools"
python="${PYTHON:-python3}"

log() { printf '[setup] %s\n' "$*" >&2; }

requirements_digest() {
  cat "$root/requirements.txt" "$root/constraints.txt" | sha256sum | cut -d' ' -f1
  "$python" -c 'import sys; print(sys.version)'
}

ensure_venv() {
  if ! "$venv/bin/python" -c 'import sys' 2>/dev/null; then
    log "creating $venv"
    rm -rf "$venv"
    "$python" -m venv "$venv"
  fi
  local stamp="$venv/.uwb-requirements" wanted
  wanted="$(requirements_digest)"
  if [[ -f "$stamp" && "$(cat "$stamp")" == "$wanted" ]]; then
    return
  fi
  log "installing pinned requirements (about a minute on a new venv)"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
    -r "$root/requirements.txt" -c "$root/constraints.txt"
  "$venv/bin/python" "$root/scripts/fix_wheel_cmake_paths.py" "$venv"
  printf '%s\n' "$wanted" > "$stamp"
}

build_inputs_digest() {
  # --symlink-install links Python sources, so only build inputs count: package manifests,
  # interfaces, setup files, launch files and config/ (installed into the packages' share
  # directories). Names, sizes and times, so that added, changed and deleted inputs all
  # trigger a build.
  cat "$venv/.uwb-requirements" "$root/colcon.meta"
  find "$root/src" "$root/config" -type f \( -name setup.py -o -name '*.launch.py' \
    -o \( -not -name '*.py' -not -name '*.pyc' \) \) \
    -printf '%p %s %T@\n' | sort
}

colcon_build() {
  # The venv is the underlay: it holds the ROS wheels' share/ and CMake configs.
  (
    cd "$root"
    export AMENT_PREFIX_PATH="$venv" CMAKE_PREFIX_PATH="$venv"
    export PATH="$venv/bin:$PATH" VIRTUAL_ENV="$venv"
    colcon --log-level error build --base-paths src --symlink-install \
      --event-handlers console_cohesion- console_stderr+ status- summary+ >&2
  )
}

ensure_build() {
  local stamp="$root/install/.uwb-build" wanted
  wanted="$(build_inputs_digest | sha256sum | cut -d' ' -f1)"
  if [[ -f "$stamp" && "$(cat "$stamp")" == "$wanted" ]]; then
    return
  fi
  log "colcon build"
  if ! colcon_build; then
    # Incremental CMake state can go stale (e.g. an interface file removed): start clean.
    log "incremental build failed; building again from a clean build/ and install/"
    rm -rf "$root/build" "$root/install"
    colcon_build
  fi
  printf '%s\n' "$wanted" > "$stamp"
}

ros2_tools_digest() {
  cat "$venv/.uwb-requirements"
  find "$ros2_sources" -type f -printf '%P %s %T@\n' | sort
}

ensure_ros2_tools() {
  # The `ros2` command, launch, launch_testing and tf2_msgs are not on PyPI: on the Pi they
  # come with apt (/opt/ros/jazzy); here they are built once from ../shared/ros2 (unmodified
  # upstream Jazzy sources) into .ros2_tools, an underlay env.sh sources.
  if [[ -d /opt/ros/jazzy ]]; then
    return
  fi
  if [[ ! -d "$ros2_sources" ]]; then
    log "no $ros2_sources: the ros2 command and launch are not built (their tests will fail naming them)"
    return
  fi
  local stamp="$ros2_tools/install/.uwb-ros2-tools" wanted
  wanted="$(ros2_tools_digest | sha256sum | cut -d' ' -f1)"
  if [[ -f "$stamp" && "$(cat "$stamp")" == "$wanted" ]]; then
    return
  fi
  log "building the ros2 command, launch and tf2_msgs from $ros2_sources (about a minute, once)"
  rm -rf "$ros2_tools"
  mkdir -p "$ros2_tools"
  if ! (
    export AMENT_PREFIX_PATH="$venv" CMAKE_PREFIX_PATH="$venv"
    export PATH="$venv/bin:$PATH" VIRTUAL_ENV="$venv"
    colcon --log-base "$ros2_tools/log" build --base-paths "$ros2_sources" --build-base "$ros2_tools/build" \
      --install-base "$ros2_tools/install" --cmake-args -DBUILD_TESTING=OFF > "$ros2_tools/build.log" 2>&1
  ); then
    cat "$ros2_tools/build.log" >&2
    log "building ../shared/ros2 failed (its output above; logs in $ros2_tools/log)"
    return 1
  fi
  printf '%s\n' "$wanted" > "$stamp"
}

ensure_test_browser() {
  if [[ -x /usr/bin/chromium && -x /usr/bin/chromedriver ]]; then
    return
  fi
  if [[ "$(id -u)" != 0 ]]; then
    # The rest of the suite still runs; the browser test fails naming what is missing.
    log "chromium and chromium-driver are missing and installing them needs root: sudo apt-get install chromium chromium-driver"
    return 0
  fi
  log "installing chromium and chromium-driver (Debian) for the report's browser test"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium chromium-driver >&2
}

# One setup at a time per checkout: parallel test runs must not build into the same tree.
exec 9>"$root/.setup.lock"
flock 9
ensure_venv
ensure_ros2_tools
ensure_build
if [[ "${1:-}" == --test-browser ]]; then
  ensure_test_browser
fi
