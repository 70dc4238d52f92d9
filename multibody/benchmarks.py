"""Canonical systems for tests, docs and timings: a chain of free-free panels hinged edge to edge.

    python -m multibody.benchmarks --panels 1 2 4 --modes 5 10 20 --t-end 2 [--modal-data panel.h5]

The panel chain is the pendulum Exudyn's FFRF examples time: n panels (default: the
synthetic lattice plate 2.0 × 1.5 × 0.025 m, 202 kg, of multibody.synthetic,
or any modal data file with interfaces ``edge0`` and ``edge1``), released
horizontally under gravity, the first hinged to the ground at its edge0
marker, each next one at the previous panel's edge1, all hinge axes along y.
The cost of a step does not depend on the mesh (only the 6 × m interface
rows enter), so the synthetic plate times what a `nomo reduce` panel would.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from multibody.bodies import flexible_body
from multibody.integrator import GeneralizedAlpha
from multibody.joints import RevoluteJoint
from multibody.system import System


def lattice_panel_data(n_modes: int, damping_beta: float = 1e-4):
    """Modal data of the synthetic free-free panel (Buckens frame), interfaces edge0 (x = 0) and edge1 (x = 2 m)."""
    from multibody.synthetic import lattice, lattice_modal_data

    lat = lattice((9, 7, 2), (2.0, 1.5, 0.025), mass=202.0, EA=2e7)
    X = lat.nodes
    faces = {"edge0": np.where(X[:, 0] < 1e-9)[0], "edge1": np.where(X[:, 0] > 2.0 - 1e-9)[0]}
    return lattice_modal_data(lat, faces, n_modes, rayleigh=(0.0, damping_beta), title="lattice panel")


def panel_chain(n_panels: int, data, n_modes: int | None = None, gravity=(0.0, 0.0, -9.81), damping: bool = True,
                length: float | None = None, axis=(0.0, 1.0, 0.0)) -> System:
    """The hinged chain of ``n_panels`` bodies from ``data`` (ModalData or path), released at rest, horizontal.

    axis: the hinge axes in body (= global, at rest) coordinates; y for the lattice panel, z for a `plate`
    builder panel (thickness along y) hinged at its side_x0 / side_x1 faces."""
    sys = System(gravity=gravity)
    probe = flexible_body(data, "probe", modes=n_modes)
    e0, e1 = probe.markers["edge0"].point, probe.markers["edge1"].point
    step = e1 - e0 if length is None else np.array([length, 0.0, 0.0])
    prev = sys.ground.marker("hinge0", e0)
    for i in range(n_panels):
        b = sys.add_body(flexible_body(data, f"panel{i + 1}", modes=n_modes, damping=damping))
        sys.set_initial(b, position=i * step)
        sys.add_joint(RevoluteJoint(f"hinge{i}", prev, b.marker("edge0"), axis=tuple(axis)))
        prev = b.marker("edge1")
    return sys


def time_chain(n_panels: int, n_modes: int, t_end: float = 2.0, dt: float = 1e-3, data=None, repeat: int = 3,
               **integrator_options) -> dict:
    """ms per step (best of ``repeat`` runs) and the counters of the last run."""
    data = lattice_panel_data(n_modes) if data is None else data
    best = np.inf
    for _ in range(repeat):
        sys = panel_chain(n_panels, data, n_modes)
        integ = GeneralizedAlpha(sys, dt, output_every=max(1, int(round(0.01 / dt))), **integrator_options)
        t0 = time.perf_counter()
        res = integ.run(t_end)
        best = min(best, (time.perf_counter() - t0) / res.counters.steps * 1e3)
    c = res.counters
    return {"panels": n_panels, "modes": n_modes, "ms_per_step": best, "steps": c.steps,
            "newton_per_step": c.newton_iterations / c.steps, "factorizations": c.factorizations,
            "max_g": res.max_constraint, "real_time_factor": dt * 1e3 / best}


def main(argv=None) -> int:
    """Command line: time the panel chain for every --modes × --panels combination and print a table; returns 0."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--panels", type=int, nargs="+", default=[1, 4])
    ap.add_argument("--modes", type=int, nargs="+", default=[10])
    ap.add_argument("--t-end", type=float, default=2.0)
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--tol", type=float, default=1e-10)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--modal-data", default=None, help="a modal data file with interfaces edge0 and edge1")
    args = ap.parse_args(argv)
    print(f"{'panels':>6} {'modes':>5} {'ms/step':>8} {'newton/step':>11} {'LU':>5} {'max|g|':>9} {'RTF':>6}")
    for m in args.modes:
        data = args.modal_data or lattice_panel_data(m)
        for n in args.panels:
            r = time_chain(n, m, args.t_end, args.dt, data, args.repeat, tol=args.tol)
            print(f"{n:6d} {m:5d} {r['ms_per_step']:8.3f} {r['newton_per_step']:11.2f} {r['factorizations']:5d} "
                  f"{r['max_g']:9.2e} {r['real_time_factor']:6.2f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
