#!/usr/bin/env bash
# Make this checkout ready to run: a .venv with the pinned ROS 2 Jazzy wheels and the
# project's dependencies, the CMake include-path fix those wheels need, and a colcon build.
# Idempotent: each step is skipped when its inputs have not changed since it last succeeded.
# --test-browser (scripts/test.sh): also Debian's headless Chromium and its driver, which the
# report's browser test drives, when they are missing (apt-get, as root).
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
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
ensure_build
if [[ "${1:-}" == --test-browser ]]; then
  ensure_test_browser
fi
