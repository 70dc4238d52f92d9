#!/usr/bin/env bash
#SBATCH --job-name=nomo-reference
#SBATCH --output=nomo-reference-%j.log
# sbatch -n RANKS mpi_runs/reference.sbatch CASE.toml OUT.h5
set -euo pipefail
case=${1:?case file}; out=${2:?output .h5}
here=${SLURM_SUBMIT_DIR:-$(pwd)}
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
srun "$here/.venv/bin/nomo" reference "$case" -o "$out" --json > "${out%.h5}.json"
