#!/usr/bin/env bash
# One command for the tests on a fresh machine: install what is missing (install.sh), then run the
# README's test command, `python -m pytest -q` (what .ci/run runs; one worker per core, by pyproject's
# addopts: -n auto --dist loadgroup, tests/_xdist_units.py). Arguments go to pytest (-n 0: one process):
#   bash environments/test.sh                     # the whole suite
#   bash environments/test.sh tests/unit/core -k config
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(dirname "$here")"
source "$here/python.sh"
bash "$here/install.sh"
cd "$repo"
exec "$py" -m pytest -q "$@"
