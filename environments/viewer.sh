#!/usr/bin/env bash
# The release viewer's build (docs/viewer.md), run by environments/install.sh:
#   1. Chromium (Debian package) for the browser tests and the report's grasp pictures, when missing
#      and apt-get is there (root); DEXDATA_CHROMIUM=skip leaves it out;
#   2. three.js and esbuild from the npm registry, exactly as package-lock.json pins them (npm ci),
#      bundled into src/dexdata/view/web/dist/viewer.js (git-ignored), which `dexdata view` serves.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
web="$(dirname "$here")/src/dexdata/view/web"

if [ "${DEXDATA_CHROMIUM:-}" != "skip" ] && ! command -v chromium > /dev/null; then
  if command -v apt-get > /dev/null && [ "$(id -u)" = 0 ]; then
    DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends chromium fonts-liberation > /dev/null \
      || { apt-get update > /dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends chromium fonts-liberation > /dev/null; }
  else
    echo "note: no chromium and no root apt-get: the viewer's browser tests and the report's grasp grid need it" >&2
  fi
fi

command -v npm > /dev/null || { echo "error: npm (node 20) is needed to build the viewer (src/dexdata/view/web)" >&2; exit 1; }
(cd "$web" && npm ci --no-audit --no-fund --loglevel=error && npm run --silent build)
test -s "$web/dist/viewer.js"
echo "viewer built: $web/dist/viewer.js"
