#!/usr/bin/env bash
# Makes bench/pytorch/.venv with the PyTorch + Gymnasium reference's packages (requirements.txt:
# torch 2.15.0 from PyPI, several GB with its CUDA libraries, and Gymnasium 1.4.0 with Box2D).
# Outside CI; needs python3 (3.10 or newer) and PyPI.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
python3 -m venv "$here/.venv"
"$here/.venv/bin/pip" install --quiet --disable-pip-version-check -r "$here/requirements.txt"
echo "bench/pytorch/.venv is ready"
