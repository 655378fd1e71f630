#!/usr/bin/env bash
# Makes bench/fidelity/.venv with the original environments at the versions the specs name:
# Gymnasium 1.4.0 with Box2D (LunarLander), Gymnasium-Robotics 1.4.2 and MuJoCo 3.3.7 (Fetch;
# MuJoCo 4 breaks Gymnasium-Robotics). Outside CI; needs python3 (3.10 or newer) and PyPI.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
python3 -m venv "$here/.venv"
"$here/.venv/bin/pip" install --quiet --disable-pip-version-check -r "$here/requirements.txt"
echo "bench/fidelity/.venv is ready"
