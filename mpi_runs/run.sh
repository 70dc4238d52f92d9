#!/usr/bin/env bash
# mpirun -n RANKS nomo ARGS..., with one BLAS thread per rank (MUMPS uses no OpenMP here;
# one BLAS thread per rank was as fast as two, measured on the 2-core machine at 147k DOFs).
set -euo pipefail
if [ $# -lt 2 ]; then echo "usage: $0 RANKS nomo-arguments..." >&2; exit 2; fi
ranks=$1; shift
here=$(cd "$(dirname "$0")/.." && pwd)
nomo=${NOMO:-$here/.venv/bin/nomo}
[ -x "$nomo" ] || { echo "$0: $nomo not found: run 'make setup' first (or set NOMO)" >&2; exit 2; }
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
flags=(-n "$ranks")
if [ "$(id -u)" = 0 ]; then flags+=(--allow-run-as-root); fi
if [ "$ranks" -gt "$(nproc)" ]; then flags+=(--oversubscribe); fi
exec mpirun "${flags[@]}" "$nomo" "$@"
