#!/usr/bin/env bash
# Set up rom2fmu on a fresh machine and run its main job on the built-in geometry:
#   ./bootstrap.sh            create .venv (Python >= 3.12), install rom2fmu with its test
#                             tools, then build out/demo.fmu from the built-in bifurcation
#   ./bootstrap.sh --no-demo  only create .venv and install
set -euo pipefail
cd "$(dirname "$0")"

find_python() {
    local candidate
    for candidate in "${PYTHON:-}" python3.13 python3.12 python3; do
        [ -n "$candidate" ] || continue
        if command -v "$candidate" >/dev/null 2>&1 &&
           "$candidate" -c 'import sys; sys.exit(sys.version_info < (3, 12))' 2>/dev/null; then
            command -v "$candidate"; return 0
        fi
    done
    # pyenv installs that are not the global version
    for candidate in "${PYENV_ROOT:-$HOME/.pyenv}"/versions/3.1[2-9]*/bin/python3; do
        if [ -x "$candidate" ]; then echo "$candidate"; return 0; fi
    done
    return 1
}

if [ ! -x .venv/bin/python ]; then
    python=$(find_python) || { echo "bootstrap: no Python >= 3.12 found (the vmtk wheels need it); set PYTHON=/path/to/python3.12" >&2; exit 2; }
    echo "bootstrap: creating .venv with $python"
    "$python" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e '.[test]'
# numba compiles the Newton step's kernels, and the ensemble's, once into its cache (about a
# minute each), so that the first run of a network with stenoses, valves or chambers, and the
# first ensemble, do not; the solver's warm-up also builds the single run's Newton step ahead
# of time, which a run loads without importing numba; a failure is not fatal
echo "bootstrap: compiling the solver's kernels (once)"
.venv/bin/python -m rom2fmu.solver.warm_up || true
.venv/bin/python -m rom2fmu.ensemble.warm_up || true
# bytecode of rom2fmu's own modules, which an environment with PYTHONDONTWRITEBYTECODE never
# writes for an editable install (about 0.1 s of every command's start-up)
.venv/bin/python -m compileall -q rom2fmu > /dev/null || true

if [ "${1:-}" != "--no-demo" ]; then
    mkdir -p out
    .venv/bin/rom2fmu demo -o out/demo.fmu
fi
