#!/usr/bin/env bash
# Check the real-scan data folder against its SHA256SUMS: scripts/data.sh [DIR]. DIR defaults to what the
# experiments read: $RIGIDBENCH_DATA, else ../shared/data beside the project (experiments/datasets.py).
# No folder is not a failure (the experiments that need it are skipped with a warning): say where the data comes
# from. A folder whose files are missing or differ from its SHA256SUMS fails.
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-${RIGIDBENCH_DATA:-../shared/data}}
if [ ! -d "$dir" ]; then
    cat >&2 <<SOURCES
warning: no data folder at $dir: the ICP experiments on real scans will be skipped.
To run them, put the data in a folder and point RIGIDBENCH_DATA (or --data-dir) at it, laid out as
  stanford_bunny/      the Stanford 3D Scanning Repository's bunny range scans and bun.conf,
                       http://graphics.stanford.edu/data/3Dscanrep/
  small_gicp/          source.ply, target.ply and T_target_source.txt from https://github.com/koide3/small_gicp (data/)
  geotransformer_3dmatch_demo/  src.npy, ref.npy and gt.npy from https://github.com/qinzheng93/GeoTransformer (data/demo)
  trajectories/        evo's test data, https://github.com/MichaelGrupp/evo (test/data, commit 26d0953)
with a SHA256SUMS (sha256sum of every file, paths relative to the folder) for this check.
SOURCES
    exit 0
fi
if [ ! -f "$dir/SHA256SUMS" ]; then
    echo "error: $dir has no SHA256SUMS to check it against; make one there with:" >&2
    echo "  (cd $dir && find . -type f ! -name SHA256SUMS -printf '%P\\n' | sort | xargs sha256sum > SHA256SUMS)" >&2
    exit 1
fi
if ! (cd "$dir" && sha256sum --check --quiet --strict SHA256SUMS); then
    echo "error: the data in $dir differs from its SHA256SUMS (above): fetch those files again" >&2
    exit 1
fi
echo "data: $(grep -c . "$dir/SHA256SUMS") files in $dir match SHA256SUMS"
