#!/usr/bin/env bash
# The project's main job, for now a short demo over real DDS on loopback: publish the UTIL
# anchor constellation and read it back from another process. Sets up what is missing first.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$root/env.sh"
exec python "$root/scripts/demo.py" "$@"
