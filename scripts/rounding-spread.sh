#!/usr/bin/env bash
# Regenerate every result under platform variants into DIR/<variant>, then print how far rounding moved each
# column (scripts/rounding_spread.py) from the first variant. Variants: this machine as it is; numpy's SIMD
# dispatch off (baseline loops only); one BLAS thread; OpenBLAS's Haswell kernels (what AMD Zen CPUs get) and
# its Nehalem (SSE-only) kernels. Two run at a time.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?usage: scripts/rounding-spread.sh DIR}
dispatch=$(.venv/bin/python -c "from numpy._core._multiarray_umath import __cpu_dispatch__; print(' '.join(__cpu_dispatch__))")
run() {
    local name=$1
    shift
    echo "== $name: ${*:-(as is)}" >&2
    env "$@" .venv/bin/rigidbench reproduce --out "$out/$name" >"$out/$name.log" 2>&1
}
mkdir -p "$out"
run default & run no-simd-dispatch NPY_DISABLE_CPU_FEATURES="$dispatch" & wait
run one-blas-thread OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 & run openblas-haswell OPENBLAS_CORETYPE=Haswell & wait
run openblas-nehalem OPENBLAS_CORETYPE=Nehalem
.venv/bin/python scripts/rounding_spread.py "$out"/default "$out"/no-simd-dispatch "$out"/one-blas-thread \
    "$out"/openblas-haswell "$out"/openblas-nehalem
