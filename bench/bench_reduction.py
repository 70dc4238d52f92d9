"""Reduction benchmark on the default panel refined to >= 150,000 DOFs, printed side by side in one run.

    .venv/bin/python bench/bench_reduction.py [--size 0.047] [--quick] [--modes 20] [--tol 1e-10]
                                              [--ranks 1 2] [--skip-scipy] [--skip-reduce] [--json OUT.json]
    .venv/bin/python bench/bench_reduction.py --large [--size 0.0165] [--ranks 1 2] [--modes 20]

1. Eigen solve, 20 elastic modes of the free panel, same matrices and tolerance:
   reduction.eigenmodes with the block method (reference/algebra/block_lanczos.py, the
   default for free bodies: MUMPS block solves of 8 right-hand sides, the six rigid modes
   deflated) and with SLEPc's Krylov–Schur (shift-and-invert, MUMPS Cholesky, one solve per
   basis vector), each with its phases (SLEPc's factorisation, solves and orthogonalisation
   from PETSc's log), against the bound: one factorisation of K − σM plus one solve per
   wanted mode, timed in the same run. Then scipy.sparse.linalg.eigsh with shift-invert on
   K, M converted to CSR — default ``eigsh(sigma=...)`` (SuperLU, COLAMD) and eigsh given
   ``splu(K − σM, permc_spec="MMD_AT_PLUS_A")`` as OPinv, scipy's best ordering here (about
   2x faster than the default). eigsh cannot deflate, so it computes 20 + 6 pairs and the
   six rigid ones are dropped. Targets: the eigen solve within 1.5x of the bound, >= 4x
   faster than default eigsh and >= 3x faster than the splu variant; the frequencies must
   agree.
2. Frequency-response modes for every carried load of all the panel's interfaces
   (reduction.frm: one factorisation of K − ω₀²M, the loads solved as one block) against
   the 20-mode eigen solve (target: less time).
3. The whole ``nomo reduce examples/bodies/panel.toml --set mesh.size=...`` on 1 and 2
   ranks (the launch flags of tests/conftest.py), each phase of its JSON ``timings_s``
   side by side, so the phase that does not scale shows (target: 2 ranks >= 1.5x).

``--large`` runs only this: the panel refined to 1,019,175 DOFs (``nomo mesh panel --size 0.0165``),
``nomo reduce`` with ``--modes`` eigenmodes plus the body file's frm of its interfaces, on each of
``--ranks``, printing each phase, the wall time and the peak resident memory of all ranks together
(sampled every 0.2 s from /proc). Targets: under 5 minutes on 2 ranks, within 24 GB. ``--size`` with
``--large`` tries the script on a smaller panel first.

Parts 1 and 2 run in this process on one rank, with one BLAS thread (set below unless
given), as MUMPS and SuperLU both use BLAS. Run it alone on the machine: with another
process on the 2 cores the 2-rank timings mean nothing (a 2-rank run measured 1.4x slower than 1 rank that way); the load
average is printed before each part.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):   # before numpy/PETSc load BLAS
    os.environ.setdefault(_var, "1")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from tests.conftest import _env, mpirun_prefix  # noqa: E402 - same launch flags as the tests

BODY = "examples/bodies/panel.toml"
# Q2 hexahedra, 2 layers (meshes/panel.py): 0.047 m -> 156,015 DOFs (0.048 m: 149,115); 0.3 m -> 17,235.
DEFAULT_SIZE = 0.047
QUICK_SIZE = 0.3
# nomo mesh panel --size 0.0165: 1,019,175 DOFs (Q2 hexahedra, 2 layers)
LARGE_SIZE = 0.0165
LARGE_TARGET_S = 300.0       # 2 ranks
LARGE_TARGET_GB = 24.0
RIGID = 6
# Agreement of the frequencies. Ritz values: eigsh works on the pencil with the six rigid modes
# in it, so ν = 1/(λ − σ) spans ~1e5 and the solves with K − σM (condition ~1e12) leave its
# Ritz values of the elastic modes off their own vectors' Rayleigh quotients by up to 6e-8 in λ
# (measured on the --quick panel, with tol 1e-10 and 1e-14 alike): 1e-6 in f. Rayleigh quotients
# φᵀKφ/φᵀMφ of each solver's vectors (error ~ residual²) must agree to 1e-8.
RITZ_AGREE = 1e-6
RQ_AGREE = 1e-8


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min)"


def other_cores(seconds: float = 2.0) -> float:
    """Cores kept busy by other processes, measured from /proc/stat while this one sleeps.

    The load average lags by minutes and counts this benchmark's own work; this does not.
    """
    def sample():
        with open("/proc/stat") as fh:
            v = [int(x) for x in fh.readline().split()[1:]]
        return sum(v), v[3] + v[4]             # total, idle + iowait
    try:
        t0, i0 = sample()
        time.sleep(seconds)
        t1, i1 = sample()
    except OSError:
        return float("nan")
    return (1.0 - (i1 - i0) / max(t1 - t0, 1)) * (os.cpu_count() or 1)


def touch_memory(gb: float) -> float:
    """Write ``gb`` GB once and free it; returns the seconds it took.

    On this kind of virtual machine memory a process touches for the first time costs ~1.5 s
    per GB (measured: 5 GB in 7.2 s, the same again 0.5 s), which would be charged to whichever
    solver runs first; touching it up front takes that artefact out of every timing below.
    """
    import numpy as np

    t = time.perf_counter()
    a = np.ones(int(gb * 1e9) // 8)
    del a
    return time.perf_counter() - t


def quiet_line() -> tuple[float, str]:
    busy = other_cores()
    return busy, f"other processes busy on {busy:.2f} of {os.cpu_count()} cores; {load()}"


def build(size: float):
    from mpi4py import MPI

    from reduction.body_file import load_body_file
    from reduction.reduce_body import _case_for
    from reference.model import build_model

    bf = load_body_file(os.path.join(ROOT, BODY), {"mesh.size": size})
    model = build_model(_case_for(bf), MPI.COMM_WORLD, allow_free=True)
    model.K, model.M    # assembled on first use: here, not inside the first timed solve
    return bf, model


def to_csr(A):
    """A PETSc AIJ matrix (one rank) as scipy CSR."""
    import scipy.sparse as sp

    ai, aj, av = A.getValuesCSR()
    return sp.csr_matrix((av, aj, ai), shape=A.getSize())


def elastic_hz(eigenvalues, vectors, Kc, Mc):
    """(Ritz frequencies, Rayleigh-quotient frequencies) in Hz of eigsh's pairs, the six rigid (≈ 0) out."""
    import numpy as np

    lam = np.asarray(eigenvalues).real
    idx = np.argsort(np.abs(lam))[RIGID:]
    idx = idx[np.argsort(lam[idx])]
    V = vectors[:, idx]
    rq = np.einsum("ij,ij->j", V, Kc @ V) / np.einsum("ij,ij->j", V, Mc @ V)
    return np.sqrt(lam[idx]) / (2 * math.pi), np.sqrt(rq) / (2 * math.pi)


# PETSc log events of SLEPc's solve, summed into the phases the breakdown prints (inclusive times:
# KSPSolve holds the MUMPS solves, BVOrthogonalize the Gram–Schmidt of the Krylov basis with its
# products with M).
SLEPC_PHASES = {"factorisation": ("MatCholFctrSym", "MatCholFctrNum"), "solves": ("KSPSolve",),
                "orthogonalisation": ("BVOrthogonalize", "BVOrthogonalizeV")}


def log_events() -> dict:
    """{event: (count, seconds)} of the PETSc log events named in SLEPC_PHASES (logging begun in main)."""
    from petsc4py import PETSc

    out = {}
    for names in SLEPC_PHASES.values():
        for name in names:
            info = PETSc.Log.Event(name).getPerfInfo()
            out[name] = (int(info["count"]), float(info["time"]))
    return out


def slepc_breakdown(before: dict, after: dict, total: float) -> dict:
    """Seconds of each SLEPC_PHASES phase between two log_events() snapshots, 'rest' = total − the phases."""
    out = {ph: sum(after[e][1] - before[e][1] for e in names) for ph, names in SLEPC_PHASES.items()}
    out["n_solves"] = after["KSPSolve"][0] - before["KSPSolve"][0]
    out["rest"] = total - sum(v for k, v in out.items() if k != "n_solves")
    return out


def bench_eigen(model, n: int, tol: float, skip_scipy: bool) -> dict:
    import numpy as np
    import scipy.sparse.linalg as sla

    from reduction.eigen import DEFAULT_SHIFT
    from reduction.eigenmodes import eigenmodes

    K, M, coords = model.K, model.M, model.eb.owned_node_coordinates()
    before, phases = log_events(), {}
    t = time.perf_counter()
    em = eigenmodes(K, M, n, free=True, coords=coords, options={"eps_tol": tol}, method="krylovschur",
                    timings=phases)
    out = {"ours_s": time.perf_counter() - t, "ours_hz": em.frequencies_hz.tolist(),
           "ours_iterations": em.provenance["eigen"]["iterations"], "ours_phases": phases}
    out["ours_breakdown"] = slepc_breakdown(before, log_events(), phases["solve"])
    rq = np.sqrt(np.diag(em.project(K)) / np.diag(em.project(M))) / (2 * math.pi)
    for A in em.vectors:
        A.destroy()
    # the bound: one factorisation of K − σM (MUMPS Cholesky, SLEPc's settings) and one solve per wanted mode
    from reference.algebra.block_lanczos import dense_matrix
    from reference.algebra.direct import DirectSolver
    from reference.algebra.symmetric_storage import symmetric_combination

    S = symmetric_combination(K, M, -DEFAULT_SHIFT)
    t = time.perf_counter()
    solver = DirectSolver(S, prefix="bench_bound_", options={"mat_mumps_icntl_7": 3})
    out["bound_factor_s"] = time.perf_counter() - t
    b, x = K.createVecLeft(), K.createVecRight()
    b.setRandom()
    t = time.perf_counter()
    for _ in range(n):
        solver.solve(b, x)
    out["bound_solves_s"] = time.perf_counter() - t
    out["bound_s"] = out["bound_factor_s"] + out["bound_solves_s"]
    # what a block of right-hand sides costs on the same factor (the block method's solves)
    n_local = K.getLocalSize()[0]
    out["block_solve_ms_per_column"] = {}
    for cols in (8, 20):
        D = dense_matrix(K.getComm(), np.random.default_rng(cols).standard_normal((n_local, cols)), K.getSize()[0])
        X = D.duplicate()
        t = time.perf_counter()
        solver.ksp.getPC().getFactorMatrix().matSolve(D, X)
        out["block_solve_ms_per_column"][cols] = 1e3 * (time.perf_counter() - t) / cols
        D.destroy()
        X.destroy()
    solver.destroy()
    for obj in (S, b, x):
        obj.destroy()
    # the same with the block method (reduction.eigen METHODS): block solves of several right-hand sides
    phases = {}
    t = time.perf_counter()
    eb = eigenmodes(K, M, n, free=True, coords=coords, options={"eps_tol": tol}, method="block", timings=phases)
    out["block_s"] = time.perf_counter() - t
    out["block_steps"] = eb.provenance["eigen"]["iterations"]
    out["block_phases"] = phases
    out["block_diff"] = float(np.max(np.abs(eb.frequencies_hz / np.array(out["ours_hz"]) - 1.0)))
    for A in eb.vectors:
        A.destroy()
    if skip_scipy:
        return out
    Kc, Mc = to_csr(K), to_csr(M)
    t = time.perf_counter()
    w, V = sla.eigsh(Kc, k=n + RIGID, M=Mc, sigma=DEFAULT_SHIFT, which="LM", tol=tol)
    out["eigsh_default_s"] = time.perf_counter() - t
    found = {"eigsh_default": elastic_hz(w, V, Kc, Mc)}
    t = time.perf_counter()
    lu = sla.splu((Kc - DEFAULT_SHIFT * Mc).tocsc(), permc_spec="MMD_AT_PLUS_A")
    t_lu = time.perf_counter() - t
    op = sla.LinearOperator(Kc.shape, matvec=lu.solve, dtype=float)
    w, V = sla.eigsh(Kc, k=n + RIGID, M=Mc, sigma=DEFAULT_SHIFT, which="LM", tol=tol, OPinv=op)
    out["eigsh_splu_s"] = time.perf_counter() - t
    out["eigsh_splu_factor_s"] = t_lu
    found["eigsh_splu"] = elastic_hz(w, V, Kc, Mc)
    ours = np.array(out["ours_hz"])
    for key, (ritz, quotient) in found.items():
        out[key + "_hz"] = ritz.tolist()
        out[key + "_ritz_diff"] = float(np.max(np.abs(ritz / ours - 1.0)))
        out[key + "_rq_diff"] = float(np.max(np.abs(quotient / rq - 1.0)))
    out["agree"] = all(out[k + "_ritz_diff"] < RITZ_AGREE and out[k + "_rq_diff"] < RQ_AGREE for k in found)
    return out


def bench_frm(bf, model, first_hz: float) -> dict:
    from reduction.frm import frequency_response_modes
    from reduction.unit_loads import unit_loads
    from reference.components import LOAD_COMPONENTS

    comps = {n: LOAD_COMPONENTS[:3] if bf.carries[n] == "forces" else LOAD_COMPONENTS for n in bf.carries}
    loads = unit_loads({n: model.interfaces[n] for n in bf.carries}, comps)
    t = time.perf_counter()
    fr = frequency_response_modes(model.K, model.M, loads, free=True, first_hz=first_hz)
    prov = fr.provenance["frm"]
    return {"frm_s": time.perf_counter() - t, "n_loads": len(loads), "interfaces": len(bf.carries),
            "factorisations": prov["factorisations"], "omega0_hz": prov["omega0_hz"],
            "negative_pivots": prov["negative_pivots"], "block_method": prov["block_method"]}


def _tree_rss_bytes(root: int) -> int:
    """Resident memory (bytes) of process ``root`` and all its descendants, from /proc (Linux)."""
    parent, rss = {}, {}
    page = os.sysconf("SC_PAGE_SIZE")
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parent[int(entry)] = int(fields[1])        # ppid (field 4 of stat)
        rss[int(entry)] = int(fields[21]) * page   # rss in pages (field 24)
    total, stack, seen = 0, [root], set()
    children: dict[int, list] = {}
    for pid, pp in parent.items():
        children.setdefault(pp, []).append(pid)
    while stack:
        pid = stack.pop()
        if pid in seen:
            continue
        seen.add(pid)
        total += rss.get(pid, 0)
        stack.extend(children.get(pid, ()))
    return total


def run_reduce(size: float, ranks: int, out_dir: str, sets=()) -> dict:
    """`nomo reduce` of the panel in a subprocess on ``ranks`` ranks: its JSON summary, the process wall time
    and the peak resident memory of all its processes together (sampled every 0.2 s)."""
    import threading

    cmd = [sys.executable, "-m", "cli", "reduce", BODY, "-o", os.path.join(out_dir, f"panel-{ranks}.h5"),
           "--set", f"mesh.size={size}", "--json", "--quiet"]
    for kv in sets:
        cmd += ["--set", kv]
    if ranks > 1:
        cmd = mpirun_prefix(ranks) + cmd
    t = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    peak = [0]

    def sample():
        while proc.poll() is None:
            peak[0] = max(peak[0], _tree_rss_bytes(proc.pid))
            time.sleep(0.2)
    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    stdout, stderr = proc.communicate()
    sampler.join()
    process_s = time.perf_counter() - t
    if proc.returncode != 0:
        return {"error": (stderr.strip().splitlines() or ["?"])[-1], "process_s": process_s,
                "peak_rss_gb": peak[0] / 1e9}
    s = json.loads(stdout)
    return {"timings_s": s["timings_s"], "wall_s": s["wall_s"], "n_dofs": s["n_dofs"], "n_modes": s["n_modes"],
            "process_s": process_s, "peak_rss_gb": peak[0] / 1e9, "jit": s.get("jit")}


def bench_large(size: float, ranks, modes: int) -> dict:
    """`nomo reduce` of the refined panel with ``modes`` eigenmodes and the frm on each rank count."""
    print(f"\nlarge reduction: nomo reduce {BODY} --set mesh.size={size} --set modes.eigen={modes} "
          f"(and the body file's frm) on {', '.join(map(str, ranks))} rank(s); {quiet_line()[1]}")
    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in ranks:
            runs[r] = run_reduce(size, r, tmp, sets=[f"modes.eigen={modes}"])
            run = runs[r]
            if "error" in run:
                print(f"   {r} rank(s): error after {run['process_s']:.1f} s: {run['error']}", flush=True)
                continue
            phases = ", ".join(f"{k} {v:.1f}" for k, v in run["timings_s"].items())
            jit = run.get("jit") or {}
            print(f"   {r} rank(s): {run['n_dofs']} DOFs, {run['n_modes']} modes; wall {run['wall_s']:.1f} s "
                  f"(process {run['process_s']:.1f} s), peak memory {run['peak_rss_gb']:.2f} GB (all ranks); "
                  f"phases s: {phases}; JIT {jit.get('seconds', float('nan')):.1f} s; {load()}", flush=True)
    for r, run in runs.items():
        if "error" in run:
            continue
        ok_t = "" if r != 2 else (f" (target < {LARGE_TARGET_S:.0f} s on 2 ranks: "
                                  f"{'ok' if run['wall_s'] < LARGE_TARGET_S else 'MISSED'})")
        ok_m = f"{'ok' if run['peak_rss_gb'] < LARGE_TARGET_GB else 'MISSED'}"
        print(f"   {r} rank(s): wall {run['wall_s']:.1f} s{ok_t}; peak {run['peak_rss_gb']:.2f} GB "
              f"(target < {LARGE_TARGET_GB:.0f} GB: {ok_m})")
    return {str(r): v for r, v in runs.items()}


def _ratio(a, b) -> str:
    return f"{a / b:.2f}x" if b and a == a and b == b else "-"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", type=float, default=None,
                   help=f"panel element size in m (default {DEFAULT_SIZE}: 156,015 DOFs; --quick: {QUICK_SIZE})")
    p.add_argument("--quick", action="store_true", help=f"smoke run on a coarse panel (size {QUICK_SIZE} m, ~17k DOFs)")
    p.add_argument("--modes", type=int, default=20, help="elastic eigenmodes (default 20)")
    p.add_argument("--tol", type=float, default=1e-10, help="eigen tolerance for SLEPc and eigsh (default 1e-10)")
    p.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    p.add_argument("--skip-scipy", action="store_true")
    p.add_argument("--skip-reduce", action="store_true")
    p.add_argument("--large", action="store_true",
                   help=f"only `nomo reduce` of the panel at {LARGE_SIZE} m (1,019,175 DOFs) on --ranks, with peak memory")
    p.add_argument("--json", metavar="OUT.json", help="also write every number to this file")
    p.add_argument("--touch-gb", type=float, default=None,
                   help="memory written once before timing (default: 6 GB, 1 GB with --quick; 0: none)")
    args = p.parse_args(argv)
    size = args.size if args.size is not None else (
        LARGE_SIZE if args.large else QUICK_SIZE if args.quick else DEFAULT_SIZE)
    if not (size > 0 and args.modes >= 1 and args.tol > 0):
        p.error("--size, --modes and --tol must be positive")
    from petsc4py import PETSc

    from cli.system_info import format_info, system_info

    PETSc.Log.begin()          # the events of SLEPc's solve (log_events)

    result: dict = {"size_m": size, "modes": args.modes, "tol": args.tol}
    print("nomo reduction benchmark")
    info = system_info()
    result["system"] = info
    print(format_info(info))
    busy, line = quiet_line()
    result["other_cores_start"] = busy
    print(f"cores {os.cpu_count()}; BLAS threads in this process: OPENBLAS_NUM_THREADS="
          f"{os.environ.get('OPENBLAS_NUM_THREADS')}; {line}")

    if args.large:
        result["large"] = bench_large(size, args.ranks, args.modes)
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(result, fh, indent=1, default=str)
        return 0
    gb = args.touch_gb if args.touch_gb is not None else (1.0 if args.quick else 6.0)
    if gb > 0:
        result["touch_s"] = touch_memory(gb)
        print(f"memory warm-up: {gb:g} GB touched in {result['touch_s']:.1f} s (untimed; see touch_memory)")
    t = time.perf_counter()
    bf, model = build(size)
    n_dofs = model.eb.n_dofs
    result["n_dofs"] = n_dofs
    print(f"\npanel: mesh.size = {size} m, {n_dofs} DOFs (Q2 hexahedra), set-up and assembly "
          f"{time.perf_counter() - t:.1f} s; {load()}")

    print(f"\n1. eigen solve: {args.modes} elastic modes, tol {args.tol:g}, 1 rank")
    eig = bench_eigen(model, args.modes, args.tol, args.skip_scipy)
    result["eigen"] = eig
    rows = [("SLEPc KS, sinvert, MUMPS Cholesky, rigid deflated", eig["ours_s"], None, None)]
    bound = eig["bound_s"]
    print(f"   bound: one factorisation {eig['bound_factor_s']:.2f} s + {args.modes} solves {eig['bound_solves_s']:.2f} s "
          f"({1e3 * eig['bound_solves_s'] / args.modes:.0f} ms each; in a block of 8 / 20: "
          + " / ".join(f"{v:.0f}" for v in eig["block_solve_ms_per_column"].values()) + f" ms a column) = {bound:.2f} s")
    sb, sp_ = eig["ours_breakdown"], eig["ours_phases"]
    print(f"   SLEPc Krylov-Schur (method 'krylovschur'): {eig['ours_s']:.2f} s = {_ratio(eig['ours_s'], bound)} of the bound (target <= 1.5x): "
          + ", ".join(f"{k} {v:.2f}" for k, v in sp_.items()) + f" s; in its solve: factorisation "
          f"{sb['factorisation']:.2f}, {sb['n_solves']} solves {sb['solves']:.2f}, orthogonalisation "
          f"{sb['orthogonalisation']:.2f}, rest {sb['rest']:.2f} s (set-up, products with M)")
    bp = dict(eig["block_phases"])
    cols = bp.pop("columns solved", 0)
    print(f"   block Lanczos (method 'block', the default for free bodies, {eig['block_steps']} block steps, {cols} columns solved): "
          f"{eig['block_s']:.2f} s = {_ratio(eig['block_s'], bound)} of the bound (target <= 1.5x), "
          f"{_ratio(eig['block_s'], eig['ours_s'])} of SLEPc's: " + ", ".join(f"{k} {v:.2f}" for k, v in bp.items())
          + f" s; max |f/f_ours - 1| {eig['block_diff']:.1e}")
    if not args.skip_scipy:
        rows += [("eigsh(sigma) default (SuperLU COLAMD)", eig["eigsh_default_s"], 4.0, "eigsh_default"),
                 (f"eigsh + splu MMD_AT_PLUS_A (factor {eig['eigsh_splu_factor_s']:.1f} s)", eig["eigsh_splu_s"], 3.0,
                  "eigsh_splu")]
    rows.append(("block Lanczos (the default for free bodies)", eig["block_s"], None, None))
    print(f"   {'solver':<58} {'time s':>8} {'SLEPc faster':>13} {'block faster':>13} {'target':>20}  "
          "max |f/f_ours - 1| Ritz, RQ")
    for name, sec, target, key in rows:
        ratios = [_ratio(sec, eig[k]) if target else "" for k in ("ours_s", "block_s")]
        ok = "" if target is None else (">= %gx: SLEPc %s, block %s" % (
            target, *("ok" if sec / eig[k] >= target else "MISSED" for k in ("ours_s", "block_s"))))
        diff = "" if key is None else f"{eig[key + '_ritz_diff']:.1e}, {eig[key + '_rq_diff']:.1e}"
        print(f"   {name:<58} {sec:8.2f} {ratios[0]:>13} {ratios[1]:>13} {ok:>20}  {diff}")
    f = eig["ours_hz"]
    print(f"   frequencies (ours): {f[0]:.4f} ... {f[-1]:.4f} Hz")
    if not args.skip_scipy:
        print(f"   frequencies agree (Ritz values to {RITZ_AGREE:g}, Rayleigh quotients to {RQ_AGREE:g}): "
              f"{'yes' if eig['agree'] else 'NO'}")
    print(f"   {load()}")

    print("\n2. frequency-response modes: every carried load of every interface, one factorisation, one block")
    fr = bench_frm(bf, model, f[0])
    result["frm"] = fr
    print(f"   {fr['n_loads']} loads ({fr['interfaces']} interfaces) at ω₀/2π = {fr['omega0_hz']:.4g} Hz: "
          f"{fr['frm_s']:.2f} s, {fr['factorisations']} factorisation(s), {fr['negative_pivots']} negative pivots; "
          f"eigen solve (block, the default) {eig['block_s']:.2f} s -> frm/eigen = {fr['frm_s'] / eig['block_s']:.2f} "
          f"(target < 1: {'ok' if fr['frm_s'] < eig['block_s'] else 'MISSED'})")
    for A in (model.K, model.M):
        A.destroy()
    del model

    if not args.skip_reduce:
        busy, line = quiet_line()
        result["other_cores_reduce"] = busy
        print(f"\n3. nomo reduce {BODY} --set mesh.size={size} on {', '.join(map(str, args.ranks))} rank(s); {line}")
        if busy > 0.2:
            print("   warning: the machine is not idle: the parallel timings are not meaningful")
        runs = {}
        with tempfile.TemporaryDirectory() as tmp:
            for r in args.ranks:
                runs[r] = run_reduce(size, r, tmp)
                print(f"   {r} rank(s): " + (f"error: {runs[r]['error']}" if "error" in runs[r] else
                                             f"wall {runs[r]['wall_s']:.2f} s ({runs[r]['n_modes']} modes); {load()}"),
                      flush=True)
        result["reduce"] = {str(r): v for r, v in runs.items()}
        good = [r for r in args.ranks if "error" not in runs[r]]
        if good:
            phases = []
            for r in good:
                phases += [k for k in runs[r]["timings_s"] if k not in phases]
            header = f"   {'phase':<20}" + "".join(f"{f'{r} rank(s) s':>14}" for r in good)
            if len(good) > 1:
                header += f"{'speed-up':>10}"
            print(header)
            for ph in phases + ["wall"]:
                vals = [runs[r]["wall_s"] if ph == "wall" else runs[r]["timings_s"].get(ph, float("nan")) for r in good]
                line = f"   {ph:<20}" + "".join(f"{v:14.2f}" for v in vals)
                if len(good) > 1:
                    line += f"{_ratio(vals[0], vals[-1]):>10}"
                print(line)
            if len(good) > 1:
                sp_ = runs[good[0]]["wall_s"] / runs[good[-1]]["wall_s"]
                print(f"   {good[-1]} ranks vs {good[0]}: {sp_:.2f}x (target >= 1.5x: {'ok' if sp_ >= 1.5 else 'MISSED'})")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=1, default=str)
    return 0


if __name__ == "__main__":
    sys.exit(main())
