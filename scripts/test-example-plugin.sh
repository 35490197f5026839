#!/usr/bin/env bash
# The example plugin's own test suite, as its author runs it: installed as a separate package (into a temporary
# folder, so nothing in the environment changes), found through its entry points.
set -euo pipefail
cd "$(dirname "$0")/.."
site=$(mktemp -d)
trap 'rm -rf "$site" examples/rigidbench-example-plugin/build' EXIT
.venv/bin/python -m pip install --quiet --no-deps --no-build-isolation --no-index --target "$site" \
    ./examples/rigidbench-example-plugin
PYTHONPATH="$site" .venv/bin/python -m pytest examples/rigidbench-example-plugin/tests -q -p no:cacheprovider
