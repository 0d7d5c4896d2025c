#!/usr/bin/env bash
# Create (once) the project's virtual environment in .venv and install the pinned requirements.
# Re-running is cheap: nothing is reinstalled unless requirements.txt or setup.py changed.
# --with-browser: also Debian's headless Chromium, which the HTML-report tests look through
# (installed with apt-get when missing; the tests themselves never install anything).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
VENV=.venv
if [ ! -x "$VENV/bin/python" ]; then
  "$PY" -m venv "$VENV"
fi
stamp="$VENV/.dtwin-installed"
want=$(cat requirements.txt requirements-nodeps.txt setup.py setup.cfg | sha256sum | cut -d' ' -f1)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "bootstrap: installing pinned requirements into $VENV (log: $VENV/install.log)" >&2
  pip_install() {
    "$VENV/bin/python" -m pip install --disable-pip-version-check "$@" >>"$VENV/install.log" 2>&1 || {
      grep -v "is ignored: it is neither" "$VENV/install.log" | tail -n 30 >&2
      echo "bootstrap: pip install failed, see $VENV/install.log" >&2
      exit 1
    }
  }
  pip_install -r requirements.txt
  pip_install --no-deps -r requirements-nodeps.txt
  pip_install --no-deps --no-build-isolation -e .
  # setup.cfg puts console scripts in lib/dtwin_ros (where `ros2 run` looks); expose them on PATH too.
  for exe in "$VENV"/lib/dtwin_ros/*; do  # dtwin and the node executables (battery, ...)
    ln -sf "../lib/dtwin_ros/$(basename "$exe")" "$VENV/bin/$(basename "$exe")"
  done
  echo "$want" > "$stamp"
fi
if [ "${1:-}" = "--with-browser" ] && ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "bootstrap: installing Debian's chromium for the HTML-report tests" >&2
    { apt-get update -qq && apt-get install -y -qq chromium; } >>"$VENV/install.log" 2>&1 || {
      echo "bootstrap: apt-get install chromium failed, see $VENV/install.log" >&2
      exit 1
    }
  else
    echo "bootstrap: chromium is missing; install it: sudo apt-get install -y chromium" >&2
    exit 1
  fi
fi
