#!/usr/bin/env bash
# Run a command (default: the test suite) under the *other* Debian release
# in a cached debootstrap chroot.  Host bookworm -> trixie, host trixie ->
# bookworm.  Usage (as root):
#
#   .ci/other-release.sh                      # the default test selection
#   .ci/other-release.sh python3 -m pytest tests/reference -x -q
#   .ci/other-release.sh python3 -c "import dolfinx; print(dolfinx.__version__)"
#   .ci/other-release.sh bash                 # a shell inside, checkout at /nomo
#
# The exit code is the command's exit code (125: this script itself failed).
# The root lives in /var/cache/nomo-ci/<release>-root; delete that folder to
# rebuild it.  Documentation: docs/ci.md.
#
# Environment knobs (all optional):
#   NOMO_CI_CACHE       cache folder (default /var/cache/nomo-ci)
#   NOMO_CI_RELEASE     release to run under instead of the other one
#                       (bookworm or trixie)
#   NOMO_CI_MIRROR      Debian mirror (default http://deb.debian.org/debian)
#   NOMO_CI_NO_UNSHARE  set to 1 to mount in the host's mount namespace
#   NOMO_CI_REPORT      file to write key=value results to (used by .ci/run)
#   TEST_JOBS           pytest workers for the default command (default: nproc; 1 = serial)
#   PYTEST_ARGS         extra pytest arguments for the default command
#                       (same meaning as in the Makefile)
#   PYTEST_ADDOPTS, CI, TERM, COLUMNS, OMP_NUM_THREADS, OPENBLAS_NUM_THREADS
#   and NOMO_* (other than NOMO_CI_*) are passed into the chroot.
set -euo pipefail
export LC_ALL=C

# Bump RECIPE_VERSION whenever the way the root is built changes: the stamp
# is a hash of it, the release and the package list, and a root whose stamp
# differs is rebuilt from nothing.
RECIPE_VERSION="nomo-ci-root-5"
PACKAGES=(python3-dolfinx python3-petsc4py python3-slepc4py python3-mpi4py
          python3-gmsh gmsh python3-h5py python3-scipy python3-matplotlib
          python3-pytest python3-pytest-xdist python3-setuptools python3-pip libopenblas0-pthread
          mpi-default-bin)
CACHE=${NOMO_CI_CACHE:-/var/cache/nomo-ci}
MIRROR=${NOMO_CI_MIRROR:-http://deb.debian.org/debian}
SELF="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd -P)/$(basename "${BASH_SOURCE[0]}")"
REPO="$(cd "$(dirname "$SELF")/.." && pwd -P)"

exec {LOGFD}>&2   # messages go here even while a step's output goes to a log
log() { printf 'other-release: %s\n' "$*" >&"$LOGFD"; }
die() { log "error: $*"; exit 125; }
since() { awk -v a="$1" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.1fs", b - a }'; }
T0=${NOMO_CI_T0:-$EPOCHREALTIME}

[[ $(id -u) == 0 ]] || die "must run as root (it uses chroot and mount)"

# ---------------------------------------------------------------- release
HOST_REL=$( . /etc/os-release 2>/dev/null && echo "${VERSION_CODENAME:-}" ) || HOST_REL=
if [[ -n ${NOMO_CI_RELEASE:-} ]]; then
    OTHER=$NOMO_CI_RELEASE
else
    case $HOST_REL in
        bookworm) OTHER=trixie ;;
        trixie)   OTHER=bookworm ;;
        *) die "host release '${HOST_REL:-unknown}' (VERSION_CODENAME in /etc/os-release) is" \
               "not bookworm or trixie; set NOMO_CI_RELEASE=bookworm|trixie to choose one" ;;
    esac
fi
case $OTHER in bookworm|trixie) ;; *) die "NOMO_CI_RELEASE must be bookworm or trixie, not '$OTHER'" ;; esac

ROOT="$CACHE/$OTHER-root"
LOCK="$CACHE/$OTHER.lock"
STAMP_FILE=".nomo-ci-stamp"          # inside the root
STAMP=$(printf '%s\n' "$RECIPE_VERSION" "$OTHER" "${PACKAGES[@]}" | sha256sum | cut -c1-16)

stamp_ok() { [[ -f $ROOT/$STAMP_FILE && $(head -n1 "$ROOT/$STAMP_FILE") == "$STAMP" ]]; }

# ------------------------------------------------------------ exudyn (optional)
install_exudyn() {
    local root=$1 pyver hostpy wheels=$1/var/tmp/nomo-wheels
    pyver=$(in_chroot "$root" python3 -c 'import sys; print("%d.%d" % sys.version_info[:2])' </dev/null) || pyver=
    for hostpy in "$REPO/.venv/bin/python" python3; do
        command -v "$hostpy" >/dev/null 2>&1 && "$hostpy" -m pip --version >/dev/null 2>&1 && break
        hostpy=
    done
    mkdir -p "$wheels"
    if [[ -n $pyver && -n $hostpy ]] \
        && "$hostpy" -m pip download -q --disable-pip-version-check --timeout 20 --retries 1 --no-deps \
               --only-binary=:all: --python-version "$pyver" -d "$wheels" exudyn </dev/null >>"$CACHE/$OTHER-apt.log" 2>&1 \
        && in_chroot "$root" sh -c 'python3 -m pip install -q --break-system-packages --no-index --no-deps \
               --disable-pip-version-check /var/tmp/nomo-wheels/exudyn-*.whl' </dev/null >>"$CACHE/$OTHER-apt.log" 2>&1
    then
        log "exudyn installed (wheel for Python $pyver fetched by the host's pip)"
    else
        log "exudyn not installed (optional: its tests skip; log $CACHE/$OTHER-apt.log)"
    fi
    rm -rf "$wheels"
}

# ------------------------------------------------------------ mount helpers
# Mount points under $CACHE as this mount namespace sees them, newest last.
mounts_under() {
    awk -v p="$1/" 'index($2, p) == 1 { print $2 }' /proc/self/mounts \
        | sed 's/\\040/ /g'
}
# Remove a folder only if nothing is mounted below it (never follow into /dev
# or the checkout).
safe_rm() {
    local d=$1
    [[ -n $d && $d == "$CACHE"/* && -d $d ]] || return 0
    if [[ -n $(mounts_under "$d") ]]; then
        log "warning: not removing $d: still has mounts"; return 1
    fi
    rm -rf --one-file-system -- "$d"
}
umount_one() {
    umount "$1" 2>/dev/null || umount -l "$1" 2>/dev/null || log "warning: could not unmount $1"
}
# Unmount stale mounts (a killed earlier run) below $CACHE, innermost first.
clean_stale_mounts() {
    local m
    mounts_under "$CACHE" | tac | while IFS= read -r m; do
        log "unmounting stale mount $m"
        umount_one "$m"
    done
}

MOUNTS=()          # mount stack of this run
do_mount() {       # do_mount TARGET MOUNT-ARGS...
    local target=$1; shift
    mkdir -p "$target"
    mount "$@" "$target"
    MOUNTS+=("$target")
}
umount_all() {
    local i
    for (( i = ${#MOUNTS[@]} - 1; i >= 0; i-- )); do umount_one "${MOUNTS[i]}"; done
    MOUNTS=()
}
# The pseudo file systems a Debian root needs (apt's postinst scripts and
# OpenMPI's shared memory both need them).
mount_system() {
    local r=$1
    do_mount "$r/proc"    -t proc proc -o nosuid,nodev,noexec
    do_mount "$r/sys"     -t sysfs sysfs -o ro,nosuid,nodev,noexec
    do_mount "$r/dev"     --bind /dev
    do_mount "$r/dev/pts" --bind /dev/pts
    do_mount "$r/dev/shm" -t tmpfs shm -o mode=1777,nosuid,nodev
    do_mount "$r/tmp"     -t tmpfs tmp -o mode=1777,nosuid,nodev
}

# Kill what is still running inside the chroot of this mount namespace
# (readlink /proc/PID/root names the chroot), TERM then KILL.
kill_chroot_procs() {
    local r=$1 myns p pids=() try
    myns=$(readlink /proc/self/ns/mnt)
    for try in 1 2 3 4 5 6 7 8 9 10 11; do
        pids=()
        for p in /proc/[0-9]*; do
            [[ $(readlink "$p/root" 2>/dev/null) == "$r" ]] || continue
            [[ $(readlink "$p/ns/mnt" 2>/dev/null) == "$myns" ]] || continue
            pids+=("${p#/proc/}")
        done
        (( ${#pids[@]} )) || return 0
        if (( try == 1 )); then
            log "stopping ${#pids[@]} process(es) left in the chroot"
            kill -TERM "${pids[@]}" 2>/dev/null || true
        elif (( try == 11 )); then
            kill -KILL "${pids[@]}" 2>/dev/null || true
        fi
        sleep 0.5
    done
}

# ------------------------------------------------------- traps and children
CHILD=           # pid of the command running in the chroot
ACTIVE_ROOT=     # root the mounts and processes belong to
BUILD_DIR=       # half-built root, removed on any exit
SUMMARY=
cleanup() {
    local rc=$?
    trap '' INT TERM HUP
    trap - EXIT
    if [[ -n $CHILD ]]; then kill -TERM "$CHILD" 2>/dev/null || true; fi
    if [[ -n $ACTIVE_ROOT ]]; then kill_chroot_procs "$ACTIVE_ROOT"; fi
    wait 2>/dev/null || true
    umount_all
    if [[ -n $BUILD_DIR ]]; then safe_rm "$BUILD_DIR" || true; fi
    if [[ -n $SUMMARY ]]; then log "$SUMMARY"; fi
    exit "$rc"
}
on_signal() { log "caught SIG$1, cleaning up"; exit $(( 128 + $2 )); }
trap cleanup EXIT
trap 'on_signal INT 2' INT
trap 'on_signal TERM 15' TERM
trap 'on_signal HUP 1' HUP

# Run in the background and wait, so that a signal to this script is handled
# at once (bash runs traps only between foreground commands).  Standard input
# is passed on explicitly (background jobs get /dev/null otherwise).
run_child() {
    local rc=0
    "$@" <&0 &
    CHILD=$!
    wait "$CHILD" || rc=$?
    CHILD=
    return "$rc"
}

# in_chroot R COMMAND...: run COMMAND inside root R with a clean environment,
# in /nomo if it is mounted, in the background (run_child); the pid in CHILD
# is the command's own pid (env, chroot and sh all exec).
in_chroot() {
    local r=$1; shift
    local envs=(
        HOME=/root
        PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
        LANG=C.UTF-8
        DEBIAN_FRONTEND=noninteractive
        PYTHONPATH=/nomo
        PYTHONDONTWRITEBYTECODE=1
        "PYTEST_ADDOPTS=-p no:cacheprovider${PYTEST_ADDOPTS:+ $PYTEST_ADDOPTS}"
        # OpenMPI as root without the refusal, and without OpenMPI 5's TCP
        # warning ("Unable to find reachable pairing ...").  See docs/ci.md.
        OMPI_ALLOW_RUN_AS_ROOT=1
        OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
        OMPI_MCA_btl=^tcp
    )
    local v
    for v in CI TERM COLUMNS OMP_NUM_THREADS OPENBLAS_NUM_THREADS; do
        [[ -n ${!v:-} ]] && envs+=("$v=${!v}")
    done
    while IFS= read -r v; do
        [[ $v == NOMO_CI_* ]] || envs+=("$v=${!v}")
    done < <(compgen -e | grep '^NOMO_' || true)
    run_child env -i "${envs[@]}" /usr/sbin/chroot "$r" /bin/sh -c \
        'if [ -d /nomo ]; then cd /nomo; else cd /; fi; exec "$@"' sh "$@"
}

deb_version() {  # deb_version ROOT PACKAGE -> upstream version (no epoch/revision)
    dpkg-query --admindir="$1/var/lib/dpkg" -W -f='${Version}' "$2" 2>/dev/null \
        | sed -e 's/^[0-9]*://' -e 's/[-+~].*//' || true
}

# ---------------------------------------------------------------- building
build_root() {
    local t
    if ! command -v debootstrap >/dev/null; then
        log "installing debootstrap on the host"
        t=$EPOCHREALTIME
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq debootstrap </dev/null >/dev/null \
            || { apt-get update -qq </dev/null && DEBIAN_FRONTEND=noninteractive \
                 apt-get install -y -qq debootstrap </dev/null >/dev/null; } \
            || die "could not install debootstrap"
        log "debootstrap installed [$(since "$t")]"
    fi
    BUILD_DIR=$(mktemp -d "$CACHE/$OTHER-root.build.XXXXXX")
    chmod 755 "$BUILD_DIR"      # mktemp makes it 0700: / must be world-readable
    ACTIVE_ROOT=$BUILD_DIR
    log "building $OTHER root in $BUILD_DIR (stamp $STAMP)"

    t=$EPOCHREALTIME
    run_child debootstrap --variant=minbase "$OTHER" "$BUILD_DIR" "$MIRROR" </dev/null \
        > "$CACHE/$OTHER-debootstrap.log" 2>&1 \
        || { tail -n 30 "$CACHE/$OTHER-debootstrap.log" >&2 || true
             die "debootstrap failed (full log: $CACHE/$OTHER-debootstrap.log)"; }
    log "debootstrap --variant=minbase $OTHER done [$(since "$t")]"

    cp -L /etc/resolv.conf "$BUILD_DIR/etc/resolv.conf"
    # No daemons may start inside.
    printf '#!/bin/sh\nexit 101\n' > "$BUILD_DIR/usr/sbin/policy-rc.d"
    chmod 755 "$BUILD_DIR/usr/sbin/policy-rc.d"

    t=$EPOCHREALTIME
    mount_system "$BUILD_DIR"
    in_chroot "$BUILD_DIR" apt-get update -qq </dev/null \
        || die "apt-get update failed inside the $OTHER root"
    in_chroot "$BUILD_DIR" apt-get install -y -q --no-install-recommends \
        "${PACKAGES[@]}" </dev/null > "$CACHE/$OTHER-apt.log" 2>&1 \
        || { tail -n 30 "$CACHE/$OTHER-apt.log" >&2 || true
             die "apt-get install failed inside the $OTHER root (full log: $CACHE/$OTHER-apt.log)"; }
    in_chroot "$BUILD_DIR" apt-get clean </dev/null
    # Exudyn, the optional `bench` extra, as `make setup` installs it in the host's venv, so that its
    # cross-check tests run under this release too. The wheel is fetched by the host's pip (which knows
    # this machine's index and certificates) for the root's Python, then installed inside from the
    # file. Not fatal: without PyPI those tests skip.
    install_exudyn "$BUILD_DIR"
    kill_chroot_procs "$BUILD_DIR"
    umount_all
    log "apt-get install of ${#PACKAGES[@]} packages done [$(since "$t")]"

    { echo "$STAMP"
      echo "# nomo CI root: release=$OTHER recipe=$RECIPE_VERSION built=$(date -u +%FT%TZ)"
      echo "# packages: ${PACKAGES[*]}"; } > "$BUILD_DIR/$STAMP_FILE"

    # Swap into place: rename is atomic; a root without the right stamp is
    # never used, a half-built one is never at $ROOT.
    local old=
    if [[ -e $ROOT ]]; then
        old="$CACHE/$OTHER-root.old.$$"
        mv -T "$ROOT" "$old"
    fi
    mv -T "$BUILD_DIR" "$ROOT"
    BUILD_DIR=
    ACTIVE_ROOT=
    if [[ -n $old ]]; then safe_rm "$old" || true; fi
    log "root ready: $ROOT ($(du -sh --one-file-system "$ROOT" 2>/dev/null | cut -f1))"
}

# Processes that hold the lock file open (for the "waiting" messages).
lock_holders() {
    local fd out=()
    for fd in /proc/[0-9]*/fd/*; do
        [[ $(readlink "$fd" 2>/dev/null) == "$LOCK" ]] || continue
        fd=${fd#/proc/}; fd=${fd%%/*}
        [[ $fd == "$$" || $fd == "$BASHPID" ]] || out+=("$fd($(tr '\0' ' ' < "/proc/$fd/cmdline" 2>/dev/null | cut -c1-60))")
    done
    printf '%s\n' "${out[@]}" | sort -u | tr '\n' ' '
}

# ------------------------------------------------- stage 1: host namespace
# Take the lock (shared: several runs may use the root at once; exclusive to
# clean up after killed runs or to (re)build), then re-execute this script in
# a private mount namespace, so that its mounts are invisible to the host and
# vanish with it even after `kill -9`.  The traps unmount in any case.
if [[ ${NOMO_CI_STAGE:-} != inner ]]; then
    mkdir -p "$CACHE"
    exec 9>>"$LOCK"
    t_lock=$EPOCHREALTIME
    if ! flock -n -s 9; then
        log "waiting for $LOCK (a rebuild by another run), held by: $(lock_holders)"
        flock -s 9
    fi
    stale() {
        [[ -n $(mounts_under "$CACHE") ]] \
            || compgen -G "$CACHE/$OTHER-root.build.*" >/dev/null \
            || compgen -G "$CACHE/$OTHER-root.old.*" >/dev/null
    }
    NEED_BUILD=0
    if stale || ! stamp_ok; then
        if ! flock -n -x 9; then
            log "waiting for other runs under $OTHER to finish (exclusive lock $LOCK)," \
                "held by: $(lock_holders)"
            flock -x 9
        fi
        clean_stale_mounts
        for d in "$CACHE/$OTHER-root.build."* "$CACHE/$OTHER-root.old."*; do
            [[ -e $d ]] || continue
            log "removing leftover $d"
            safe_rm "$d" || die "cannot remove $d (mounted?)"
        done
        [[ -z $(mounts_under "$CACHE") ]] || die "mounts below $CACHE could not be removed"
        stamp_ok || NEED_BUILD=1
    fi
    NOMO_CI_T_LOCK=$(since "$t_lock")
    export NOMO_CI_T_LOCK NOMO_CI_NEED_BUILD=$NEED_BUILD NOMO_CI_T0=$T0
    if [[ ${NOMO_CI_NO_UNSHARE:-0} != 1 ]] && unshare --mount --propagation private true 2>/dev/null; then
        export NOMO_CI_STAGE=inner NOMO_CI_NS=private
        trap - EXIT INT TERM HUP
        exec unshare --mount --propagation private -- "$BASH" "$SELF" "$@"
    fi
    export NOMO_CI_NS=host
    [[ ${NOMO_CI_NO_UNSHARE:-0} == 1 ]] \
        || log "note: unshare unavailable, mounting in the host's mount namespace"
fi

# ------------------------------------------- stage 2: (private) namespace
T_LOCK=${NOMO_CI_T_LOCK:-0.0s}
t=$EPOCHREALTIME
if [[ ${NOMO_CI_NEED_BUILD:-0} == 1 ]]; then
    build_root
    ROOT_STATE=built
else
    stamp_ok || die "root $ROOT has no matching stamp (internal error)"
    ROOT_STATE=reused
fi
T_ROOT=$(since "$t")
flock -s 9   # downgrade: others may use the root now

DOLFINX=$(deb_version "$ROOT" python3-dolfinx)
PYVER=$(deb_version "$ROOT" python3)
PETSC=$(deb_version "$ROOT" python3-petsc4py)
log "$OTHER root $ROOT_STATE [$T_ROOT] (host ${HOST_REL:-?}, lock wait $T_LOCK, mounts: $NOMO_CI_NS namespace)"
log "$OTHER: DOLFINx $DOLFINX, Python $PYVER, petsc4py $PETSC"

t=$EPOCHREALTIME
ACTIVE_ROOT=$ROOT
mount_system "$ROOT"
do_mount "$ROOT/nomo" --bind "$REPO"
T_MOUNT=$(since "$t")

if (( $# == 0 )); then
    # shellcheck disable=SC2206  # PYTEST_ARGS is split on spaces, as make does
    # One pytest worker per core, as `make test` (TEST_JOBS=1: serial).
    jobs=${TEST_JOBS:-$(nproc)}
    xdist=() blas=()
    if (( jobs > 1 )); then   # and one BLAS thread per worker, as `make test`
        xdist=(-n "$jobs" --dist loadfile)
        blas=(env "OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1}" "OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}")
    fi
    set -- "${blas[@]}" python3 -m pytest -p no:cacheprovider "${xdist[@]}" ${PYTEST_ARGS:-}
fi
log "running in $OTHER: (cd /nomo && $*)"
t=$EPOCHREALTIME
rc=0
in_chroot "$ROOT" "$@" || rc=$?
T_CMD=$(since "$t")

t=$EPOCHREALTIME
kill_chroot_procs "$ROOT"
umount_all
ACTIVE_ROOT=
T_UMOUNT=$(since "$t")

if [[ -n ${NOMO_CI_REPORT:-} ]]; then
    { echo "release=$OTHER"; echo "dolfinx=$DOLFINX"; echo "python=$PYVER"; echo "rc=$rc"
      echo "root_state=$ROOT_STATE"; echo "t_root=$T_ROOT"; echo "t_cmd=$T_CMD"; } > "$NOMO_CI_REPORT"
fi
SUMMARY="$OTHER (DOLFINx $DOLFINX): exit $rc; times: lock $T_LOCK, root $T_ROOT ($ROOT_STATE), mount $T_MOUNT, command $T_CMD, unmount $T_UMOUNT, total $(since "$T0")"
exit "$rc"
