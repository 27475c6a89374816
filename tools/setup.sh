#!/usr/bin/env bash
# Set up lfud: create the virtual environment .venv in the repository root (Python 3.12) and
# install lfud in editable mode with its test extras and MetaWorld (the second robot and task of the suite). Safe to run again: it does nothing when
# .venv is already up to date with pyproject.toml.
#
# Python: $LFUD_PYTHON if set, else python3.12 on PATH, else pyenv's 3.12, else python3 if it is 3.12/3.13.
set -euo pipefail
cd "$(dirname "$0")/.."

usable() { "$1" -c 'import sys, venv; sys.exit(0 if (3, 12) <= sys.version_info[:2] < (3, 14) else 1)' >/dev/null 2>&1; }

find_python() {
    local candidates=()
    [[ -n "${LFUD_PYTHON:-}" ]] && candidates+=("$LFUD_PYTHON")
    candidates+=(python3.12)
    if command -v pyenv >/dev/null 2>&1; then
        candidates+=("$(pyenv root)"/versions/3.12*/bin/python3)
    fi
    candidates+=("$HOME"/.pyenv/versions/3.12*/bin/python3 /usr/bin/python3.12 /usr/local/bin/python3.12 python3 python3.13)
    for py in "${candidates[@]}"; do
        if [[ -x "$py" ]] || command -v "$py" >/dev/null 2>&1; then
            if usable "$py"; then echo "$py"; return 0; fi
        fi
    done
    return 1
}

stamp=".venv/.lfud-installed"
extras="test,metaworld"
want="$( (cat pyproject.toml; echo "extras=$extras") | sha256sum | cut -d' ' -f1)"  # a new extra reinstalls too
if [[ -x .venv/bin/python ]] && [[ -f "$stamp" ]] && [[ "$(cat "$stamp")" == "$want" ]]; then
    echo "lfud: .venv is up to date"
else
    PY="$(find_python)" || { echo "lfud: Python 3.12 is required (lerobot 0.6 needs >=3.12); install it or set LFUD_PYTHON=/path/to/python3.12" >&2; exit 1; }
    if [[ -x .venv/bin/python ]] && usable .venv/bin/python; then
        echo "lfud: updating .venv (pyproject.toml changed)"
    else
        echo "lfud: creating .venv with $PY ($("$PY" --version 2>&1)); the first install downloads about 4 GB (torch and its CUDA libraries) and takes 3-6 minutes"
        free_kb="$(df --output=avail -k . 2>/dev/null | tail -n 1 | tr -d ' ')"
        if [[ "$free_kb" =~ ^[0-9]+$ ]] && (( free_kb < 8 * 1024 * 1024 )); then
            echo "lfud: warning: only $((free_kb / 1024 / 1024)) GB free on $(df --output=target . | tail -n 1); .venv needs about 7 GB" >&2
        fi
        rm -rf .venv
        "$PY" -m venv .venv
    fi
    .venv/bin/python -m pip install --quiet --upgrade pip
    # mujoco 4's files belong to the mujoco-core distribution: installing mujoco 3.x over it would mix the two.
    if .venv/bin/python -m pip show --quiet mujoco-core >/dev/null 2>&1; then
        echo "lfud: removing mujoco 4 (mujoco, mujoco-core, mujoco-studio*) before installing the pinned mujoco"
        .venv/bin/python -m pip uninstall --quiet -y mujoco mujoco-core mujoco-studio mujoco-studio-wasm
    fi
    .venv/bin/python -m pip install --progress-bar off --quiet -e ".[$extras]"
    echo "$want" > "$stamp"
    echo "lfud: installed into .venv"
fi

# Headless rendering needs EGL (Mesa); it is part of most desktop/server images.
if ! .venv/bin/python -c "import ctypes; ctypes.CDLL('libEGL.so.1')" >/dev/null 2>&1; then
    if [[ $(id -u) -eq 0 ]] && command -v apt-get >/dev/null 2>&1; then
        echo "lfud: installing EGL/Mesa for headless rendering (apt-get)"
        apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1 >/dev/null
    else
        echo "lfud: warning: libEGL.so.1 not found; install libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1 for headless rendering" >&2
    fi
fi
