#!/usr/bin/env bash
# Every example reference case on RANKS ranks: OUTDIR/<case>.h5 and OUTDIR/<case>.json.
set -euo pipefail
ranks=${1:?ranks}; outdir=${2:?output folder}
here=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$outdir"
for case in "$here"/examples/reference/*.toml; do
  name=$(basename "$case" .toml)
  echo "== $name ($ranks ranks)" >&2
  "$here/mpi_runs/run.sh" "$ranks" reference "$case" -o "$outdir/$name.h5" --json > "$outdir/$name.json"
done
