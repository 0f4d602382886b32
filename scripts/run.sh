#!/usr/bin/env bash
# The project's main job: localise the eight shipped UTIL flights with the ESKF and compare
# each with the placement bound of the arena's anchors (scripts/evaluate_util.py; arguments
# go to it). Sets up what is missing first.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$root/env.sh"
exec python "$root/scripts/evaluate_util.py" "$@"
