#!/usr/bin/env bash
# Makes .cache/torch-venv with PyTorch (CPU use of the PyPI wheel, which pulls its CUDA
# dependency wheels: ~4 GB) for `giraf bench train`. A benchmark reference only: nothing in the
# crate or its tests needs it. Safe to run twice.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
venv=.cache/torch-venv
if [ -x "$venv/bin/python" ] && "$venv/bin/python" -c 'import torch' 2>/dev/null; then
    exit 0
fi
python3 -m venv "$venv"
"$venv/bin/pip" install --disable-pip-version-check -q torch==2.15.0 numpy==2.4.6
"$venv/bin/python" -c 'import torch; print("torch", torch.__version__)'
