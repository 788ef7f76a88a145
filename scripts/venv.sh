#!/usr/bin/env bash
# Create or refresh the project's virtual environment in .venv.
# torch==2.13.0 goes in first: it is the CPU wheel on this machine's disk, and having it
# installed stops anything later (the `rl` extra) from pulling a multi-GB CUDA build.
set -euo pipefail
cd "$(dirname "$0")/.."
stamp=.venv/.installed
if [ -f "$stamp" ] && [ "$stamp" -nt pyproject.toml ] && [ "$stamp" -nt scripts/venv.sh ]; then
    exit 0
fi
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet "torch==2.13.0"
.venv/bin/python -m pip install --quiet -e ".[rl,dev]"
# compile the planner's numba kernel once now, so its machine code is on disk before the
# first `micromouse plan` (which then only loads it)
.venv/bin/python -c "from planner.route.fastest import compile_kernel; compile_kernel()"
touch "$stamp"
