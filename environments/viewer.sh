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

if ! command -v npm > /dev/null && command -v apt-get > /dev/null && [ "$(id -u)" = 0 ]; then
  DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends nodejs npm > /dev/null \
    || { apt-get update > /dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends nodejs npm > /dev/null; }
fi
command -v npm > /dev/null || { echo "error: npm (node >= 18) is needed to build the viewer (src/dexdata/view/web)" >&2; exit 1; }
# up to date: the bundle is newer than the lockfile and every source of the page (a no-op install)
if [ -s "$web/dist/viewer.js" ] && [ -z "$(find "$web" -maxdepth 1 -newer "$web/dist/viewer.js" \( -name '*.js' -o -name '*.json' -o -name '*.html' \))" ]; then
  echo "viewer up to date: $web/dist/viewer.js"
  exit 0
fi
(cd "$web" && npm ci --no-audit --no-fund --loglevel=error && npm run --silent build)
test -s "$web/dist/viewer.js"
echo "viewer built: $web/dist/viewer.js"
