#!/usr/bin/env bash
# One command for the default build on a fresh machine: install what is missing (install.sh), then
# run the workflow. Arguments go to snakemake (default: --cores 2, the embedded default config):
#   bash environments/run.sh                                   # data/releases/dexdata-default/0.1.0/
#   bash environments/run.sh --cores 2 --configfile config/ci.yaml
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(dirname "$here")"
source "$here/python.sh"
bash "$here/install.sh"
cd "$repo"
if [ "$#" -eq 0 ]; then
  set -- --cores 2
fi
exec "$py" -m snakemake "$@"
