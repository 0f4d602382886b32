#!/usr/bin/env bash
# The project's main job: the system evaluation (scripts/evaluate_system.py; arguments go to
# it): the UTIL flights through the live graph, judged against the placement bound, and the
# report. Sets up what is missing first.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$root/env.sh"
exec python "$root/scripts/evaluate_system.py" "$@"
