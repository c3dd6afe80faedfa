#!/usr/bin/env bash
# Everything that needs a GPU, in one command that finishes within 10 minutes on one GPU
# (issue 22): the tests that render on it, the render bench and the quality curve on
# --device gpu. Run it from a checkout with the test install done (bash install.sh --test);
# put its figures in docs/PERFORMANCE.md with the card's name.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv || true
"$PY" -c "import bpy; print('bpy', bpy.app.version_string)"
timeout 120 "$PY" -m pytest -q tests/test_cli_and_resume.py -k "device_gpu"
timeout 240 "$PY" bench/render_bench.py --device gpu --preview-frames 10 --paper-frames 2 --memory-frames 0 \
    --modes default
timeout 200 "$PY" bench/quality_curve.py --device gpu --scenes apartment_0 hotel_0 --samples 4 16 64 \
    --configs today lean --reference-samples 1024
