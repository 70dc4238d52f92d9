#!/usr/bin/env bash
# The portability check: the tests whose tolerances sit near round-off (pytest marker `roundoff`,
# bounds from tests/tolerances.py) under several OpenBLAS kernels and with 1 and 2 BLAS threads.
# Another processor of the same kind picks another OpenBLAS kernel (another summation order, other
# FMA use) and so other round-off; a bound that one kernel meets and another does not fails here
# before it lands.  Run before submitting (`make test-portability`); documentation: docs/ci.md.
#
#   .ci/portability.sh [PYTHON]          # default .venv/bin/python, else /usr/bin/python3
#
# Environment (optional):
#   NOMO_PORTABILITY_KERNELS  kernels to try (default "Haswell Zen SkylakeX Sandybridge Nehalem");
#                             those this processor cannot run are left out and reported
#   NOMO_PORTABILITY_THREADS  BLAS thread counts (default "1 2")
#   TEST_JOBS                 pytest workers per run (default: the number of cores)
#   PYTEST_ARGS               extra pytest arguments (e.g. "-x")
# Exit code: 0 if every combination passed, 1 otherwise.
set -uo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
PY=${1:-}
if [[ -z $PY ]]; then
    if [[ -x .venv/bin/python ]]; then PY=.venv/bin/python; else PY=/usr/bin/python3; fi
fi
KERNELS=${NOMO_PORTABILITY_KERNELS:-"Haswell Zen SkylakeX Sandybridge Nehalem"}
THREADS=${NOMO_PORTABILITY_THREADS:-"1 2"}
# pytest workers per run, as `make test` (TEST_JOBS=1: serial; needs pytest-xdist otherwise).
JOBS=${TEST_JOBS:-$(nproc)}
XDIST=()
if (( JOBS > 1 )) && "$PY" -c "import xdist" 2>/dev/null; then XDIST=(-n "$JOBS" --dist loadfile); fi

flags=" $(grep -m1 '^flags' /proc/cpuinfo | cut -d: -f2) "
has() { local f; for f in "$@"; do [[ $flags == *" $f "* ]] || return 1; done; }
# What each OpenBLAS kernel needs (OpenBLAS's own dynamic-arch checks, driver/others/dynamic.c).
runs() {
    case $1 in
        SkylakeX|CooperLake|SapphireRapids) has avx512f avx512bw avx512dq avx512vl ;;
        Haswell|Zen) has avx2 fma ;;
        Sandybridge) has avx ;;
        Nehalem) has sse4_2 ;;
        Prescott|Core2|Penryn|Dunnington) has sse3 ;;
        *) return 1 ;;
    esac
}

run_kernels=() skipped=()
for k in $KERNELS; do
    if runs "$k"; then run_kernels+=("$k"); else skipped+=("$k"); fi
done
cpu=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')
echo "portability: $cpu, $(nproc) cores; kernels ${run_kernels[*]} × BLAS threads $THREADS (pytest -m roundoff)"
(( ${#skipped[@]} )) && echo "portability: left out (this processor lacks their instructions): ${skipped[*]}"

fails=0 rows=()
for k in "${run_kernels[@]}"; do
    for t in $THREADS; do
        log=$(mktemp /tmp/nomo-portability.XXXXXX)
        got=$(OPENBLAS_VERBOSE=2 OPENBLAS_CORETYPE=$k "$PY" -c "import numpy" 2>&1 | sed -n 's/^Core: //p' | head -n1)
        t0=$EPOCHREALTIME
        # shellcheck disable=SC2086
        OPENBLAS_CORETYPE=$k OPENBLAS_NUM_THREADS=$t OMP_NUM_THREADS=$t \
            "$PY" -m pytest -p no:cacheprovider -q -m "roundoff and not slow" "${XDIST[@]}" ${PYTEST_ARGS:-} >"$log" 2>&1
        rc=$?
        dt=$(awk -v a="$t0" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.0f", b - a }')
        last=$(grep -E '^nomo tests ' "$log" | tail -n1)
        [[ -n $last ]] || last=$(tail -n1 "$log")
        if (( rc == 0 )); then
            status=ok
        else
            status=FAILED; fails=$((fails + 1))
            echo "---- $k, $t thread(s): failures (log $log)"
            grep -E '^(FAILED|ERROR) ' "$log" | head -n 20
        fi
        rows+=("$(printf '%-12s %-12s %7s %5ss  %s' "$k" "${got:-?}" "$t" "$dt" "$status: $last")")
        [[ $status == ok ]] && rm -f "$log"
    done
done
echo
printf '%-12s %-12s %7s %6s  %s\n' kernel "in use" threads time result
printf '%s\n' "${rows[@]}"
(( fails == 0 )) && echo "portability: all ${#rows[@]} combinations passed" \
                 || echo "portability: $fails of ${#rows[@]} combinations FAILED"
(( fails == 0 ))
