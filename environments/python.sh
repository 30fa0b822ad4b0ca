# Sourced by install.sh, run.sh and test.sh: sets `py`, the Python they install into and run with.
#   $PYTHON if set; else the active virtual environment; else the checkout's .venv if there is one;
#   else python3, unless it is an externally managed system Python (PEP 668: Debian's, Ubuntu's),
#   where pip may not install: then a new .venv in the checkout.
repo="${repo:-$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)}"
if [ -n "${PYTHON:-}" ]; then
  py="$PYTHON"
elif [ -n "${VIRTUAL_ENV:-}" ]; then
  py="$VIRTUAL_ENV/bin/python"
elif [ -x "$repo/.venv/bin/python" ]; then
  py="$repo/.venv/bin/python"
elif python3 -c 'import os, sys, sysconfig; sys.exit(not os.path.exists(os.path.join(sysconfig.get_path("stdlib"), "EXTERNALLY-MANAGED")))'; then
  echo "python3 is an externally managed system Python: creating $repo/.venv" >&2
  python3 -m venv "$repo/.venv"
  py="$repo/.venv/bin/python"
else
  py="python3"
fi
export PYTHON="$py"
