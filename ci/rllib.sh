#!/usr/bin/env bash
# RLlib's example (examples/rllib_ppo.py) and its test (tests_rllib/) in a virtual
# environment of their own: ray[rllib] 2.61 pins gymnasium==1.2.2, the main environment has
# gymnasium 1.4 (the package and stable-baselines3 run unchanged on either). The package
# goes in with --no-deps and its base dependencies by hand, so pip does not move gymnasium.
#   bash ci/rllib.sh                 # builds $RLLIB_VENV (default: a fresh temp folder)
#   RLLIB_VENV=/tmp/rllib-venv bash ci/rllib.sh   # reuse one between runs
set -euo pipefail
cd "$(dirname "$0")/.."
root="$(pwd)"
if [ -z "${RLLIB_VENV:-}" ]; then
    tmp="$(mktemp -d)"
    trap 'rm -rf "$tmp"' EXIT
    RLLIB_VENV="$tmp/rllib-venv"
fi
if [ ! -x "$RLLIB_VENV/bin/python" ]; then
    python3 -m venv "$RLLIB_VENV"
fi
py="$RLLIB_VENV/bin/python"
"$py" -m pip install --quiet --upgrade pip
"$py" -m pip install --quiet torch==2.13.0          # the CPU build, before Ray's deps
"$py" -m pip install --quiet "ray[rllib]==2.61.*"   # pulls gymnasium==1.2.2
"$py" -m pip install --quiet --no-deps -e "$root"
# the package's base dependencies (gymnasium and numpy come with ray[rllib]); tqdm for
# lsdiff-bench; onnx and onnxruntime for the .onnx export; pytest
"$py" -m pip install --quiet numba scipy tomli-w tqdm onnx onnxruntime pytest
"$py" - <<'PY'
from importlib.metadata import version
print("rllib venv:", {p: version(p) for p in ("ray", "gymnasium", "torch", "numpy", "numba")})
assert version("gymnasium") == "1.2.2", version("gymnasium")
PY
RAY_USAGE_STATS_ENABLED=0 "$py" -m pytest tests_rllib -q -p no:cacheprovider
