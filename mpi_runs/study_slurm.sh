#!/usr/bin/env bash
# A study as Slurm jobs: the reference on all the job's ranks, then one array task per variant, then
# the table from the finished variants. Each step writes its result atomically into DIR, so a task
# that is killed or fails is simply resubmitted (`--only NAME`), and the collect step lists what is
# missing. Submit from the repository, after `make setup`:
#
#   mpi_runs/study_slurm.sh antiroll_bar_static /scratch/antiroll 4     (a library study, or a study file)
#
# prints the three job ids. RANKS is the ranks of each step (default 1). SBATCH_OPTS (optional) is
# passed to every sbatch (e.g. "--partition=short --time=02:00:00"). The steps are plain commands:
#   mpi_runs/run.sh RANKS study STUDY -o DIR --reference-only
#   mpi_runs/run.sh RANKS study STUDY -o DIR --only NAME        (one per variant: nomo study STUDY --list)
#   mpi_runs/run.sh 1 study STUDY -o DIR --collect
# The same for every kind of study: a scene study's first step runs its reference levels until they
# converge; a task of a scene variant reduces on its RANKS and simulates on rank 0.
set -euo pipefail
study=${1:?usage: $0 STUDY.toml DIR [RANKS]}; dir=${2:?usage: $0 STUDY.toml DIR [RANKS]}; ranks=${3:-1}
here=$(cd "$(dirname "$0")/.." && pwd)
nomo=${NOMO:-$here/.venv/bin/nomo}
command -v sbatch >/dev/null || { echo "$0: sbatch not found (this submits Slurm jobs)" >&2; exit 2; }
[ -x "$nomo" ] || { echo "$0: $nomo not found: run 'make setup' first (or set NOMO)" >&2; exit 2; }
mapfile -t variants < <("$nomo" study "$study" --list)     # also checks the study file before submitting
[ ${#variants[@]} -gt 0 ] || { echo "$0: $study has no variants" >&2; exit 2; }
mkdir -p "$dir/slurm"
names_file="$dir/slurm/variants.txt"
printf '%s\n' "${variants[@]}" > "$names_file"
common=(--parsable --ntasks="$ranks" --output="$dir/slurm/%x-%A_%a.out" ${SBATCH_OPTS:-})
ref=$(sbatch "${common[@]}" --job-name=study-reference \
      --wrap="'$here/mpi_runs/run.sh' $ranks study '$study' -o '$dir' --reference-only")
arr=$(sbatch "${common[@]}" --job-name=study-variant --dependency=afterok:"$ref" --array=1-${#variants[@]} \
      --wrap="name=\$(sed -n \"\${SLURM_ARRAY_TASK_ID}p\" '$names_file'); '$here/mpi_runs/run.sh' $ranks study '$study' -o '$dir' --only \"\$name\"")
col=$(sbatch --parsable --ntasks=1 --output="$dir/slurm/%x-%j.out" ${SBATCH_OPTS:-} --job-name=study-collect \
      --dependency=afterany:"$arr" --wrap="'$here/mpi_runs/run.sh' 1 study '$study' -o '$dir' --collect")
echo "reference $ref, variants $arr (${#variants[@]} tasks), collect $col; results in $dir"
