"""Our integrator against Exudyn, side by side in one run, on the same modal data: the hinged panel chain.

    .venv/bin/python bench/bench_exudyn.py [--panel lattice|fe] [--panels 1 2 4] [--modes 5 10 20] [--t-end 20]
                                           [--window 4] [--ladder 4e-3 2e-3 1e-3 5e-4] [--quick] [--no-exudyn]
                                           [-o out/bench-exudyn]

Two panels (--panel): ``lattice`` (default, below) and ``fe``: the FE panel of bench/cases/fe_panel.toml
(aluminium plate 2.0 × 1.5 × 0.025 m, P2 tetrahedra, 13,707 DOFs, 202.5 kg, 20 free-free Buckens eigenmodes,
Rayleigh β = 1e-4 s, full mode shapes), reduced once by ``nomo reduce ... --exudyn`` into OUT/cache (keyed by
the body file's hash; about 2 s); m = 5, 10 use its first m modes. Ours reads the .h5 (flexible_body, the
interfaces edge0 = side_x0 at x = 0 and edge1 = side_x1 at x = 2 m); Exudyn gets the exported .npz cut to m
modes (ObjectFFRFreducedOrderInterface.SetWithDictionary) and MarkerSuperElementRigid on all 93 nodes of each
edge face with the file's patch-area weights (∫N_k dA / A: 0 at the 32 P2 vertex nodes, the dual of our Bᵀ's
translation). The plate's thickness is along y, so there the hinge axes are z and gravity is −y; the compared
corner is (2, 0, 0). Its default ladder is 2e-3 1e-3 5e-4 2.5e-4 s (the corner ringing of 5 modes at 27–79 Hz
needs 5e-4 s or less). Everything else (accuracy, timing, report) is as for the lattice.

The lattice model (both codes): n = 1, 2, 4 free-free synthetic lattice panels (multibody.synthetic: 9 × 7 × 2
point masses and bars, 2.0 × 1.5 × 0.025 m, 202 kg — the panel of multibody.benchmarks), m = 5, 10, 20
free-free eigenmodes each (scipy eigh, Buckens/mean-axis frame, the six rigid modes left out,
mass-normalised), stiffness-proportional Rayleigh damping β = 1e-4 s on the modal coordinates (same
matrix D = β K_r in both), hinged edge to edge (the first to the ground, axes along y), released at rest,
horizontal, under gravity g = −9.81 m/s² z. Generalised-α with ρ∞ = 0.9 in both, modified Newton.

* ours: multibody.GeneralizedAlpha on multibody.benchmarks.panel_chain (Lie-group index 3; tol 1e-10;
  validity monitor on, as in multibody.benchmarks);
* Exudyn: exudyn.FEM.FEMinterface filled with the lattice nodes, the lumped (diagonal) mass matrix and
  the stiffness (scipy CSR), our mode basis Ψ (3n × m) and ω², turned into ObjectFFRFreducedOrder by
  ObjectFFRFreducedOrderInterface (no rounding of the reduced matrices) with Euler-parameter rigid nodes,
  hinges ObjectJointRevoluteZ between MarkerSuperElementRigid on the 14 nodes of each edge face (equal
  weights: the least-squares rigid fit our interfaces use) and a ground MarkerBodyRigid; its implicit
  generalised-α solver (index 3, no Newmark), modified Newton, default Newton tolerances; the fast build
  (``sys.exudynFast = True``) unless --exudyn-debug-build.

Both record, every 0.02 s, each panel's frame (r, A) and modal coordinates q; the compared quantities are
computed from those by the same code for both: every hinge angle (relative rotation about y of the two
interface frames A R(Θq), Θ from the rigid fit) and the elastic displacement u = Φ_c q (body frame) of
the free corner (x = 2, y = 0, z = 0) of the last panel.

Accuracy: for each code, each Δt of the ladder is judged against a run of the SAME code at
Δt_min / 4, over the first ``--window`` seconds (the chain of 2 or 4 panels is a chaotic multiple
pendulum: over 20 s trajectories from any two step sizes separate, so a 20 s error says nothing about
Δt; the window is also what keeps the full run near 30 min on 2 cores). The target: max hinge-angle
error <= 1e-3 rad and max corner-deflection error <= 1 % of the reference's peak |u|. The largest Δt that
meets it is then timed over the full --t-end (none meeting it: "—"); ms/step is also reported at
Δt = 1e-3 s (window run).
The two codes' refined runs are compared with each other (same quantities, same window).

Threads: OPENBLAS_NUM_THREADS = OMP_NUM_THREADS = 1 (set below unless given) and Exudyn's
parallel.numberOfThreads = 1: both codes run on one core.
"""
from __future__ import annotations

import argparse
import hashlib
import os
import platform
import subprocess
import sys
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):   # before numpy loads BLAS
    os.environ.setdefault(_var, "1")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402

from multibody.benchmarks import panel_chain  # noqa: E402
from multibody.integrator import GeneralizedAlpha  # noqa: E402
from multibody.rotations import quaternion_to_matrix, rotation_vector_to_matrix  # noqa: E402
from multibody.synthetic import lattice, lattice_modal_data  # noqa: E402

GRAVITY = (0.0, 0.0, -9.81)
RHO_INF = 0.9
BETA = 1e-4                 # stiffness-proportional Rayleigh damping (s), both codes
OUT_DT = 0.02               # output period (s): a whole multiple of every ladder step
ANGLE_TARGET = 1e-3         # rad
DEFLECTION_TARGET = 1e-2    # of the reference's peak |u|
FE_BODY = os.path.join(ROOT, "bench", "cases", "fe_panel.toml")
DEFAULT_OUT = os.path.join(ROOT, "out", "bench-exudyn")
AXES = {"y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


# ------------------------------------------------------------------ the model, shared
class PanelModel:
    """The lattice panel and its modal data: nodes X (n, 3), diagonal mass, K, Ψ (3n, m), ω², interface
    node sets and rigid-fit motions, the corner node."""

    def __init__(self, n_modes: int, damping_beta: float = BETA):
        self.n_modes = n_modes
        self.lat = lattice((9, 7, 2), (2.0, 1.5, 0.025), mass=202.0, EA=2e7)   # = multibody.benchmarks
        X = self.lat.nodes
        self.faces = {"edge0": np.where(X[:, 0] < 1e-9)[0], "edge1": np.where(X[:, 0] > 2.0 - 1e-9)[0]}
        self.data = lattice_modal_data(self.lat, self.faces, n_modes, rayleigh=(0.0, damping_beta),
                                       title="lattice panel")
        self.beta = damping_beta
        self.X = X
        self.Phi = np.array(self.data["/modes/shapes"])
        self.omega2 = (2 * np.pi * np.asarray(self.data.frequencies_hz)) ** 2
        self.motion = {k: np.array(self.data[f"/interfaces/{k}/motion"]) for k in self.faces}
        self.point = {k: X[v].mean(axis=0) for k, v in self.faces.items()}
        self.corner = int(np.where((X[:, 0] > 2.0 - 1e-9) & (X[:, 1] < 1e-9) & (X[:, 2] < 1e-9))[0][0])
        self.Phi_corner = self.Phi[3 * self.corner:3 * self.corner + 3]
        self.weights = {k: np.full(v.size, 1.0 / v.size) for k, v in self.faces.items()}   # equal: our rigid fit
        self.gravity, self.axis = GRAVITY, "y"
        self.label = "free-free lattice panels (9 x 7 x 2 nodes)"


def fe_panel_paths(out_dir: str = DEFAULT_OUT) -> tuple[str, str]:
    """(modal data .h5, Exudyn .npz) of bench/cases/fe_panel.toml in OUT/cache, named by the body file's hash."""
    with open(FE_BODY, "rb") as f:
        key = hashlib.sha256(f.read()).hexdigest()[:12]
    cache = os.path.join(out_dir, "cache")
    return os.path.join(cache, f"fe_panel-{key}.h5"), os.path.join(cache, f"fe_panel-{key}.npz")


def fe_panel_files(out_dir: str = DEFAULT_OUT) -> tuple[str, str]:
    """fe_panel_paths, reduced once by `nomo reduce` if not there yet."""
    h5, npz = fe_panel_paths(out_dir)
    cache = os.path.dirname(h5)
    if not (os.path.exists(h5) and os.path.exists(npz)):
        os.makedirs(cache, exist_ok=True)
        cmd = [sys.executable, "-m", "cli", "reduce", FE_BODY, "-o", h5, "--exudyn", npz]
        print("reducing the FE panel:", " ".join(cmd), flush=True)
        t0 = time.perf_counter()
        subprocess.run(cmd, cwd=ROOT, check=True)
        print(f"  reduced in {time.perf_counter() - t0:.1f} s", flush=True)
    return h5, npz


class FEPanelModel:
    """The FE panel of bench/cases/fe_panel.toml (nomo reduce: P2 tetrahedra, 20 Buckens eigenmodes, full shapes,
    Rayleigh beta in the file), its first ``n_modes`` modes; the same attributes as PanelModel, plus the Exudyn
    fields of the exported npz cut to those modes. Plate builder axes: thickness along y, hinge faces x = 0
    (edge0 = side_x0) and x = 2 (edge1 = side_x1), hinge axes along z, gravity -y."""

    def __init__(self, n_modes: int, h5: str, npz: str):
        from reduction.modal_data import read_modal_data

        self.n_modes = m = n_modes
        self.data = read_modal_data(h5)
        d = self.data
        if d.n_modes < m:
            raise SystemExit(f"{h5}: {d.n_modes} modes, {m} asked")
        self.X = X = np.array(d["/mesh/node_coordinates"])
        self.Phi = np.array(d["/modes/shapes"])[:, :m]
        self.omega2 = (2 * np.pi * np.asarray(d.frequencies_hz[:m])) ** 2
        Kr, Dr = np.array(d["/reduced/stiffness"])[:m, :m], np.array(d["/reduced/damping"])[:m, :m]
        self.beta = float(np.trace(Dr) / np.trace(Kr))
        if not np.allclose(Dr, self.beta * Kr, rtol=1e-9, atol=1e-12 * np.abs(Dr).max()):
            raise SystemExit(f"{h5}: /reduced/damping is not stiffness-proportional (Exudyn's beta K_r)")
        names = ("edge0", "edge1")
        self.faces = {k: np.array(d[f"/interfaces/{k}/nodes"], dtype=int) for k in names}
        self.weights = {k: np.array(d[f"/interfaces/{k}/weights"], dtype=float) for k in names}
        self.motion = {k: np.array(d[f"/interfaces/{k}/motion"])[:, :m] for k in names}
        self.point = {k: np.asarray(d.attr(f"/interfaces/{k}", "point"), dtype=float).reshape(3) for k in names}
        L = X[:, 0].max()
        self.corner = int(np.argmin(np.linalg.norm(X - np.array([L, 0.0, 0.0]), axis=1)))   # the free corner
        self.Phi_corner = self.Phi[3 * self.corner:3 * self.corner + 3]
        self.gravity, self.axis = (0.0, GRAVITY[2], 0.0), "z"
        self.label = (f"free-free FE panels (bench/cases/fe_panel.toml: P2 tetrahedra, {3 * X.shape[0]:,} DOFs, "
                      f"{d.attr('/', 'title', '')})")
        with np.load(npz, allow_pickle=True) as z:
            f = {k: z[k] for k in z.files}
        f["modeBasis"] = f["modeBasis"][:, :m]
        for k in ("massMatrixReduced", "stiffnessMatrixReduced", "mPsiTildePsi"):
            f[k] = f[k][:3 * m if k == "mPsiTildePsi" else m, :m]
        f["mPsiTildePsiTilde"] = f["mPsiTildePsiTilde"][:3 * m, :3 * m]
        for k in ("mPhitTPsi", "mXRefTildePsi"):
            f[k] = f[k][:, :m]
        for k in ("mPhitTPsiTilde", "mXRefTildePsiTilde"):
            f[k] = f[k][:, :3 * m]
        info = np.array(f["infoList"])
        info[0], info[5] = m, info[4] + m
        f["infoList"] = info
        f["rigidBodyNodeType"] = str(f["rigidBodyNodeType"])
        f["postProcessingModes"] = {}
        if not np.allclose(f["modeBasis"], self.Phi, rtol=0, atol=0):
            raise SystemExit(f"{npz} and {h5}: different mode bases (reduce both in one `nomo reduce`)")
        self.exudyn_fields = f


def observables(model: PanelModel, t, A, q) -> dict:
    """t (k,), A (k, n, 3, 3), q (k, n, m) -> hinge angles (k, n) rad about the model's hinge axis, corner
    displacement (k, 3) m."""
    n = A.shape[1]

    def frame(i, name):
        Th = np.einsum("am,km->ka", model.motion[name][3:], q[:, i])
        return A[:, i] @ rotation_vector_to_matrix(Th)

    angles = []
    prev = None
    for i in range(n):
        Q0 = frame(i, "edge0")
        R = Q0 if prev is None else np.swapaxes(prev, 1, 2) @ Q0
        s, c = (R[:, 0, 2], R[:, 0, 0]) if model.axis == "y" else (R[:, 1, 0], R[:, 0, 0])
        angles.append(np.unwrap(np.arctan2(s, c)))
        prev = frame(i, "edge1")
    return {"t": np.asarray(t), "angles": np.stack(angles, axis=1), "corner": q[:, -1] @ model.Phi_corner.T}


def compare(a: dict, ref: dict, t_max: float | None = None) -> dict:
    """Max errors of a against ref at their common output times (up to t_max)."""
    ta, tr = np.round(a["t"] / OUT_DT).astype(int), np.round(ref["t"] / OUT_DT).astype(int)
    common, ia, ir = np.intersect1d(ta, tr, return_indices=True)
    if t_max is not None:
        keep = common * OUT_DT <= t_max + 1e-9
        ia, ir = ia[keep], ir[keep]
    da = np.abs(a["angles"][ia] - ref["angles"][ir]).max()
    peak = np.linalg.norm(ref["corner"][ir], axis=1).max()
    du = np.linalg.norm(a["corner"][ia] - ref["corner"][ir], axis=1).max()
    return {"angle": float(da), "corner": float(du), "corner_rel": float(du / peak), "peak": float(peak)}


def meets(err: dict) -> bool:
    return err["angle"] <= ANGLE_TARGET and err["corner_rel"] <= DEFLECTION_TARGET


# ------------------------------------------------------------------ ours
def run_ours(model: PanelModel, n_panels: int, dt: float, t_end: float) -> dict:
    sys_ = panel_chain(n_panels, model.data, model.n_modes, gravity=model.gravity, damping=True,
                       axis=AXES[model.axis])
    integ = GeneralizedAlpha(sys_, dt, RHO_INF, output_every=max(1, int(round(OUT_DT / dt))))
    t0 = time.perf_counter()
    res = integ.run(t_end)
    wall = time.perf_counter() - t0
    if not res.success:
        raise RuntimeError(f"ours, {n_panels} x {model.n_modes}, dt {dt}: {res.message}")
    bodies = [res.body(f"panel{i + 1}") for i in range(n_panels)]
    A = np.stack([quaternion_to_matrix(b["p"]) for b in bodies], axis=1)
    q = np.stack([b["q"] for b in bodies], axis=1)
    obs = observables(model, res.t, A, q)
    c = res.counters
    obs.update(wall=wall, steps=c.steps, newton=c.newton_iterations / c.steps, max_g=res.max_constraint)
    return obs


# ------------------------------------------------------------------ Exudyn
def import_exudyn(fast: bool = True):
    """The exudyn module or None (it is optional)."""
    if fast and "exudyn" not in sys.modules:
        sys.exudynFast = True
    try:
        import exudyn
        import exudyn.FEM  # noqa: F401
        import exudyn.itemInterface  # noqa: F401
    except ImportError as exc:
        print(f"exudyn is not importable ({exc}): running our side only")
        return None
    return exudyn


class ExudynChain:
    """The chain built in Exudyn from the model (FEMinterface -> ObjectFFRFreducedOrderInterface)."""

    def __init__(self, exu, model: PanelModel, n_panels: int):
        import exudyn.itemInterface as eii
        from exudyn.FEM import FEMinterface, ObjectFFRFreducedOrderInterface

        self.exu, self.model, self.n = exu, model, n_panels
        if hasattr(model, "lat"):
            fem = FEMinterface()
            fem.nodes = {"Position": model.X.copy()}
            fem.massMatrix = sp.csr_matrix(model.lat.mass_matrix())
            fem.stiffnessMatrix = sp.csr_matrix(model.lat.stiffness_matrix())
            fem.modeBasis = {"matrix": model.Phi.copy(), "type": "NormalModes"}
            fem.eigenValues = model.omega2.copy()
            cms = ObjectFFRFreducedOrderInterface(fem, roundMassMatrix=0, roundStiffnessMatrix=0)
        else:       # the npz of `nomo reduce --exudyn`, cut to m modes (what LoadFromFile does, from a dict)
            cms = ObjectFFRFreducedOrderInterface()
            cms.SetWithDictionary(model.exudyn_fields)
            cms.massMatrixFFRFreduced = np.zeros((cms.nODE2FFRFreduced, cms.nODE2FFRFreduced))
            cms.massMatrixFFRFreduced[0:3, 0:3] = cms.Mtt
            cms.massMatrixFFRFreduced[cms.nODE2rigid:, cms.nODE2rigid:] = cms.massMatrixReduced
        self.cms = cms
        self.SC = exu.SystemContainer()
        mbs = self.mbs = self.SC.AddSystem()
        ground = mbs.AddObject(eii.ObjectGround())
        prev = mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=ground, localPosition=list(model.point["edge0"])))
        step = model.point["edge1"] - model.point["edge0"]
        # the joint's z axis along the hinge axis: columns of R are the joint axes in marker coordinates
        R = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]) if model.axis == "y" else np.eye(3)
        self.sensors = []
        for i in range(n_panels):
            d = cms.AddObjectFFRFreducedOrder(mbs, positionRef=list(i * step), gravity=list(model.gravity),
                                              stiffnessProportionalDamping=model.beta)
            body = d["oFFRFreducedOrder"]
            mk = {}
            for name, nodes in model.faces.items():
                mk[name] = mbs.AddMarker(eii.MarkerSuperElementRigid(
                    bodyNumber=body, meshNodeNumbers=[int(k) for k in nodes],
                    weightingFactors=[float(w) for w in model.weights[name]], offset=[0.0, 0.0, 0.0]))
            mbs.AddObject(eii.ObjectJointRevoluteZ(markerNumbers=[prev, mk["edge0"]], rotationMarker0=R,
                                                   rotationMarker1=R))
            prev = mk["edge1"]
            OV = exu.OutputVariableType
            self.sensors.append((
                mbs.AddSensor(eii.SensorNode(nodeNumber=d["nRigidBody"], outputVariableType=OV.RotationMatrix,
                                             storeInternal=True, writeToFile=False)),
                mbs.AddSensor(eii.SensorNode(nodeNumber=d["nGenericODE2"], outputVariableType=OV.Coordinates,
                                             storeInternal=True, writeToFile=False))))
        mbs.Assemble()

    def run(self, dt: float, t_end: float, rel_tol: float | None = None) -> dict:
        exu = self.exu
        ss = exu.SimulationSettings()
        ti = ss.timeIntegration
        ti.endTime = t_end
        ti.numberOfSteps = int(round(t_end / dt))
        ti.verboseMode = 0
        ti.generalizedAlpha.spectralRadius = RHO_INF
        ti.generalizedAlpha.useIndex2Constraints = False
        ti.generalizedAlpha.useNewmark = False
        ti.generalizedAlpha.computeInitialAccelerations = True
        ti.newton.useModifiedNewton = True
        if rel_tol is not None:
            ti.newton.relativeTolerance = rel_tol
        ss.parallel.numberOfThreads = 1
        if hasattr(ss, "solution"):              # Exudyn >= 1.13 names
            ss.show.statistics = False
            ss.show.computationTime = False
            ss.solution.file.write = False
            ss.solution.sensors.writePeriod = OUT_DT
        else:
            ss.displayStatistics = False
            ss.displayComputationTime = False
            ss.solutionSettings.writeSolutionToFile = False
            ss.solutionSettings.sensorsWritePeriod = OUT_DT
        t0 = time.perf_counter()
        solver = exu.MainSolverImplicitSecondOrder()
        ok = solver.SolveSystem(self.mbs, ss)
        wall = time.perf_counter() - t0
        if not ok:
            raise RuntimeError(f"Exudyn, {self.n} x {self.model.n_modes}, dt {dt}: the solver failed")
        A, q, t = [], [], None
        for sA, sq in self.sensors:
            dA, dq = self.mbs.GetSensorStoredData(sA), self.mbs.GetSensorStoredData(sq)
            t = dA[:, 0]
            A.append(dA[:, 1:10].reshape(-1, 3, 3))
            q.append(dq[:, 1:])
        obs = observables(self.model, t, np.stack(A, axis=1), np.stack(q, axis=1))
        steps = ti.numberOfSteps
        it = solver.it
        obs.update(wall=wall, steps=steps, newton=it.newtonStepsCount / steps, jacobians=it.newtonJacobiCount,
                   max_g=float("nan"))
        return obs


# ------------------------------------------------------------------ the report
def machine() -> str:
    cpu = "?"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    blas = "?"
    try:                    # the BLAS/LAPACK libraries this process has loaded (Debian's numpy: libblas alternatives)
        import scipy.linalg  # noqa: F401
        libs = set()
        with open("/proc/self/maps") as f:
            for line in f:
                path = line.split()[-1]
                name = os.path.basename(path)
                if path.startswith("/") and name.startswith("lib") and any(
                        k in name for k in ("blas", "lapack", "mkl", "blis")):
                    libs.add(os.path.realpath(path))
        blas = ", ".join(sorted(libs)) or "?"
    except OSError:
        pass
    load = os.getloadavg() if hasattr(os, "getloadavg") else ("?",)
    return (f"CPU: {cpu}, {os.cpu_count()} cores; load average {load[0]:.2f}\n"
            f"Python {platform.python_version()}, numpy {np.__version__}, BLAS: {blas}; "
            f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')} "
            f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS')}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--panels", type=int, nargs="+", default=[1, 2, 4])
    ap.add_argument("--modes", type=int, nargs="+", default=[5, 10, 20])
    ap.add_argument("--t-end", type=float, default=20.0)
    ap.add_argument("--window", type=float, default=None, help="accuracy window (s); default 4 (quick: 0.5)")
    ap.add_argument("--ladder", type=float, nargs="+", default=None)
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: t_end 2 s, window 0.5 s, ladder 2e-3 1e-3 5e-4, dt_ref = dt_min / 2")
    ap.add_argument("--panel", choices=("lattice", "fe"), default="lattice",
                    help="lattice (default): the synthetic 9 x 7 x 2 lattice, 14-node hinge markers; fe: "
                         "bench/cases/fe_panel.toml reduced by `nomo reduce` (P2 tets, 93-node hinge markers)")
    ap.add_argument("-o", "--output", default=DEFAULT_OUT,
                    help="output folder: OUT/cache holds the reduced FE panel (default: out/bench-exudyn/)")
    ap.add_argument("--no-exudyn", action="store_true")
    ap.add_argument("--exudyn-debug-build", action="store_true", help="Exudyn's default (checked) module")
    args = ap.parse_args(argv)
    t_end = 2.0 if args.quick else args.t_end
    window = args.window if args.window is not None else (0.5 if args.quick else 4.0)
    window = min(window, t_end)
    default_ladder = [4e-3, 2e-3, 1e-3, 5e-4] if args.panel == "lattice" else [2e-3, 1e-3, 5e-4, 2.5e-4]
    ladder = sorted(args.ladder or ([2e-3, 1e-3, 5e-4] if args.quick else default_ladder), reverse=True)
    dt_ref = ladder[-1] / (2 if args.quick else 4)
    exu = None if args.no_exudyn else import_exudyn(fast=not args.exudyn_debug_build)

    print(machine())
    if exu is not None:
        version = exu.config.Version() if hasattr(exu, "config") else exu.GetVersionString()
        print(f"exudyn {version} ({'fast' if getattr(sys, 'exudynFast', False) else 'default'}"
              " build)")
    fe = fe_panel_files(args.output) if args.panel == "fe" else None

    def make_model(m):
        return FEPanelModel(m, *fe) if fe else PanelModel(m)

    probe = make_model(min(args.modes))
    g_axis = "xyz"[int(np.argmax(np.abs(probe.gravity)))]
    print(f"chain of {probe.label}, gravity {min(probe.gravity):g} m/s^2 {g_axis}, hinge axes {probe.axis}, "
          f"rho_inf {RHO_INF}, Rayleigh beta {probe.beta:g} s, simulated {t_end:g} s")
    print("Exudyn hinge markers: MarkerSuperElementRigid on " + ", ".join(
        f"{k} {v.size} nodes ({int(np.count_nonzero(probe.weights[k] > 1e-12))} with nonzero weight)"
        for k, v in probe.faces.items()) + "; weights: " + ("equal (the lattice's rigid fit)" if fe is None else
        "the patch-area weights of the modal data file (/interfaces/*/weights, int N_k dA / A)"))
    print(f"accuracy: each code against itself at dt_ref = {dt_ref:g} s over the first {window:g} s; target: hinge "
          f"angles <= {ANGLE_TARGET:g} rad and corner deflection <= {100 * DEFLECTION_TARGET:g} % of its peak; "
          f"ladder {' '.join(f'{d:g}' for d in ladder)} s; the chosen dt is timed over the full {t_end:g} s")
    codes = ["ours"] + (["exudyn"] if exu is not None else [])
    rows = []
    for m in args.modes:
        model = probe if m == probe.n_modes else make_model(m)
        for n in args.panels:
            chain = ExudynChain(exu, model, n) if exu is not None else None

            def run(code, dt, T):
                return run_ours(model, n, dt, T) if code == "ours" else chain.run(dt, T)

            row = {"panels": n, "modes": m}
            refs = {}
            for code in codes:
                refs[code] = run(code, dt_ref, window)
                errs, chosen = {}, None
                for dt in ladder:
                    try:
                        r = run(code, dt, window)
                    except RuntimeError as exc:
                        print(f"  {exc}")
                        continue
                    errs[dt] = compare(r, refs[code])
                    if dt == 1e-3 or (abs(dt - 1e-3) < 1e-12):
                        row[f"{code}_ms_1e-3"] = 1e3 * r["wall"] / r["steps"]
                        row[f"{code}_newton"] = r["newton"]
                    if chosen is None and meets(errs[dt]):
                        chosen = dt
                    print(f"  {n} x {m:2d} {code:6s} dt {dt:7.1e}: angle err {errs[dt]['angle']:.2e} rad, corner "
                          f"err {100 * errs[dt]['corner_rel']:.2e} % of {errs[dt]['peak']:.2e} m, "
                          f"{1e3 * r['wall'] / r['steps']:.3f} ms/step, {r['newton']:.2f} Newton/step", flush=True)
                row[f"{code}_dt"] = chosen
                if chosen is not None:
                    try:
                        full = run(code, chosen, t_end)
                    except RuntimeError as exc:
                        print(f"  {exc} (full run)")
                        continue
                    row[f"{code}_wall_per_s"] = full["wall"] / t_end
                    row[f"{code}_err"] = errs[chosen]
                    if code == "ours":
                        row["ours_max_g"] = full["max_g"]
                    row[f"{code}_full"] = full
            if len(codes) == 2:
                x = compare(refs["exudyn"], refs["ours"])
                row["cross"] = x
                print(f"  {n} x {m:2d} ours vs exudyn at dt_ref {dt_ref:g} over {window:g} s: angle "
                      f"{x['angle']:.2e} rad, corner {x['corner']:.2e} m ({100 * x['corner_rel']:.2e} % of peak)")
                if row.get("ours_full") and row.get("exudyn_full"):
                    y = compare(row["exudyn_full"], row["ours_full"])
                    print(f"  {n} x {m:2d} ours vs exudyn at the chosen dt over {t_end:g} s: angle {y['angle']:.2e}"
                          f" rad, corner {100 * y['corner_rel']:.2e} % of peak")
            rows.append(row)

    print()
    print("| panels × modes | ours Δt (s) | ours s/s | ours ms/step @1e-3 | Exudyn Δt (s) | Exudyn s/s | "
          "Exudyn ms/step @1e-3 | s/s ratio | ours vs Exudyn (rad / % peak) |")
    print("|---|---|---|---|---|---|---|---|---|")

    def f(v, fmt):
        return "—" if v is None else format(v, fmt)

    for r in rows:
        ratio = (r["exudyn_wall_per_s"] / r["ours_wall_per_s"]
                 if r.get("exudyn_wall_per_s") and r.get("ours_wall_per_s") else None)
        cross = r.get("cross")
        print(f"| {r['panels']} × {r['modes']} | {f(r.get('ours_dt'), 'g')} | {f(r.get('ours_wall_per_s'), '.3f')} | "
              f"{f(r.get('ours_ms_1e-3'), '.3f')} | {f(r.get('exudyn_dt'), 'g')} | "
              f"{f(r.get('exudyn_wall_per_s'), '.3f')} | {f(r.get('exudyn_ms_1e-3'), '.3f')} | {f(ratio, '.1f')} | "
              + (f"{cross['angle']:.1e} / {100 * cross['corner_rel']:.1e} |" if cross else "— |"))
    print("(s/s: wall seconds per simulated second at the largest ladder Δt meeting the target, over the full "
          f"{t_end:g} s; ms/step @1e-3: window run at Δt = 1e-3 s; ratio: Exudyn s/s ÷ ours)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
