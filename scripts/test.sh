#!/usr/bin/env bash
# Run the whole test suite (unit tests of every package, system tests, lint) from any state
# of the checkout: sets up what is missing first. Extra arguments go to pytest.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup.sh" --test-browser
# shellcheck disable=SC1091
source "$root/env.sh"
cd "$root"
exec python -m pytest "$@"
