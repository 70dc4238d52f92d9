"""What a transient run records each step, and the result it returns.

Per step: the interface motions (Bᵀu, or the finite rigid fit when nonlinear), the energies
(kinetic, strain, external work and damping dissipation by the trapezoidal rule), the Newton
iterations, and u, v at the field steps. At the end: the fields as XDMF (one staged write, so
the .xdmf/.h5 pair appears whole), the summary and the :class:`AnalysisResult`. A run that fails
at step n returns the history of steps 0 … n − 1 instead, marked incomplete (``upto``), so that
minutes of history are not lost with it.

Nonlinear runs also watch for the step-to-step (period-2Δt) oscillation that precedes the
known failure of generalised-α on nonlinear rotating problems (energy is not conserved by the
scheme there; the oscillation grows until Newton cannot follow): with a_n the acceleration,

    o_n = ‖a_{n+1} − 2a_n + a_{n−1}‖ / (‖a_{n+1}‖ + 2‖a_n‖ + ‖a_{n−1}‖)

is 1 for a pure alternation and O((ωΔt)²/4) for resolved motion. ``OSCILLATION_STEPS``
consecutive steps above ``OSCILLATION_LIMIT`` give one NumericalWarning naming t, ρ∞ and Δt
(``oscillation`` in the summary: the time it was first seen, or None).
"""
from __future__ import annotations

import os
import warnings

import numpy as np
from petsc4py import PETSc

from core.errors import NumericalWarning
from reference import dolfinx_compat as dfx
from reference.analyses.transient.options import Settings, scheme_words, stability_fix
from reference.analyses.transient.stepper import Stepper
from reference.analyses.transient.system import TransientSystem
from reference.model import ReferenceModel
from reference.results import AnalysisResult

OSCILLATION_LIMIT = 0.25
OSCILLATION_STEPS = 10


class InterfaceMotions:
    """Interface motion per step: Bᵀu (linear) or the finite rigid fit with a continuous rotation vector."""

    def __init__(self, model: ReferenceModel, nonlinear: bool):
        self.model = model
        self.fits = None
        if nonlinear:
            from reference.finite_motion import InterfaceFits

            self.fits = InterfaceFits(model.eb, model.interfaces)

    def __call__(self, u: PETSc.Vec) -> dict[str, np.ndarray]:
        """The motion (Bᵀu: translation, rotation) of every interface for displacement ``u`` (finite fits where set)."""
        if self.fits is None:
            return {name: iface.motion(u) for name, iface in self.model.interfaces.items()}
        return self.fits(u)


class Recorder:
    """Histories of a transient run (one row per step, t = 0 included) and, at the end, its result."""

    def __init__(self, model: ReferenceModel, sys: TransientSystem, s: Settings):
        self.model, self.sys, self.s = model, sys, s
        self.motions = InterfaceMotions(model, s.nonlinear)
        n = s.n_steps + 1
        self.hist = {name: np.empty((n, 6)) for name in model.interfaces}
        self.kin = np.empty(n)
        self.strain = np.empty(n)
        self.work = np.zeros(n)
        self.dissip = np.zeros(n)
        self.iterations = np.zeros(n, dtype=int)
        self.field_steps = set(s.field_steps)
        self.snapshots = []
        self.damped = bool(sys.alpha_r or sys.beta_r)
        self.warnings: list[str] = []
        self.oscillation = None          # t where the period-2Δt oscillation was first seen (nonlinear runs)
        self.oscillation_max = 0.0
        self._above = 0
        self._a_prev = sys.new_vec() if s.nonlinear else None
        self._a_diff = sys.new_vec() if s.nonlinear else None
        self._have_prev = False
        # M v_n (and K v_n) kept from the previous step for the damping power
        self._du, self._f_mid, self._v_mid, self._Mv, self._Mv_new, self._Kv, self._Kv_new = (
            sys.new_vec() for _ in range(7))

    def start(self, u: PETSc.Vec, v: PETSc.Vec) -> None:
        """Record step 0: the initial displacement u (m) and velocity v (m/s)."""
        sys = self.sys
        for name, m in self.motions(u).items():
            self.hist[name][0] = m
        self.kin[0], self.strain[0] = sys.kinetic_energy(v), sys.strain_energy(u)
        if 0 in self.field_steps:
            self.snapshots.append((0.0, u.getArray(readonly=True).copy(), v.getArray(readonly=True).copy()))
        sys.M.mult(v, self._Mv)
        if sys.beta_r:
            sys.K.mult(v, self._Kv)

    def record(self, k: int, stepper: Stepper, iterations: int) -> None:
        """Record step k from the step just solved, before ``stepper.accept()``.

        Reads the state at t_{k−1} (``stepper.u``, ``v``, ``fext``) and the one at t_k
        (``u_new``, ``v_new``, ``fext_new``): energies by the trapezoidal rule (an exact
        balance for average acceleration), interface motions and the field snapshot of t_k.
        """
        sys, dt = self.sys, self.s.dt
        u, v, u_new, v_new = stepper.u, stepper.v, stepper.u_new, stepper.v_new
        self.iterations[k] = iterations
        self._du.waxpy(-1.0, u, u_new)
        self._f_mid.waxpy(1.0, stepper.fext, stepper.fext_new)
        self.work[k] = self.work[k - 1] + 0.5 * self._f_mid.dot(self._du)
        Mv, Mv_new, Kv, Kv_new, v_mid = self._Mv, self._Mv_new, self._Kv, self._Kv_new, self._v_mid
        sys.M.mult(v_new, Mv_new)
        self.kin[k] = 0.5 * Mv_new.dot(v_new)
        if self.damped:
            # v̄ᵀ C v̄ with v̄ = (v_n + v_{n+1})/2, from the stored products M v_n (and K v_n)
            v_mid.waxpy(1.0, v, v_new)
            v_mid.scale(0.5)
            power = 0.5 * sys.alpha_r * (Mv.dot(v_mid) + Mv_new.dot(v_mid))
            if sys.beta_r:
                sys.K.mult(v_new, Kv_new)
                power += 0.5 * sys.beta_r * (Kv.dot(v_mid) + Kv_new.dot(v_mid))
                Kv_new.copy(Kv)
            self.dissip[k] = self.dissip[k - 1] + dt * power
        Mv_new.copy(Mv)
        self.strain[k] = sys.strain_energy(u_new)
        for name, m in self.motions(u_new).items():
            self.hist[name][k] = m
        if k in self.field_steps:
            self.snapshots.append((stepper.times[k], u_new.getArray(readonly=True).copy(),
                                   v_new.getArray(readonly=True).copy()))
        if self._a_prev is not None:
            self._watch(stepper, k)

    def _watch(self, stepper: Stepper, k: int) -> None:
        """The oscillation indicator o of the module docstring at step k; warn once when it persists."""
        a_new, a = stepper.problem.a_new, stepper.a
        if self._have_prev:
            self._a_diff.waxpy(-2.0, a, a_new)
            self._a_diff.axpy(1.0, self._a_prev)
            scale = a_new.norm() + 2.0 * a.norm() + self._a_prev.norm()
            o = self._a_diff.norm() / scale if scale > 0 else 0.0
            self.oscillation_max = max(self.oscillation_max, o)
            self._above = self._above + 1 if o > OSCILLATION_LIMIT else 0
            if self._above == OSCILLATION_STEPS and self.oscillation is None:
                t = float(stepper.times[k])
                self.oscillation = t
                msg = (f"nonlinear transient: a step-to-step (period 2Δt) oscillation of the accelerations for "
                       f"{OSCILLATION_STEPS} steps up to t = {t:.6g} s (indicator {o:.2f} > {OSCILLATION_LIMIT:g}) "
                       f"with {scheme_words(self.s)}: the scheme is not damping unresolved high frequencies, which "
                       f"on rotating or stiffening bodies grows until Newton fails; {stability_fix(self.s)}")
                if self.model.comm.rank == 0:
                    warnings.warn(msg, NumericalWarning, stacklevel=2)
                self.warnings.append(msg)
        a.copy(self._a_prev)
        self._have_prev = True

    def result(self, stepper: Stepper, given: bool, upto: int | None = None, failure: str = "") -> AnalysisResult:
        """Write the field snapshots (if any) and return the run's result.

        given: the initial state was passed in (u0/v0), reported as initial = "given".
        upto:  the last recorded step of a run that failed after it (None: the run is complete); the
               result then holds steps 0 … upto with ``complete = false`` and ``failure`` in the summary.
        """
        s, sc = self.s, self.s.scheme
        n = s.n_steps if upto is None else upto
        cut = slice(0, n + 1)
        kin, strain, work, dissip, iterations = (x[cut] for x in (self.kin, self.strain, self.work, self.dissip,
                                                                  self.iterations))
        field_file = write_fields(self.model, s, self.snapshots) if self.snapshots else None
        histories = {name: h[cut] for name, h in self.hist.items()}
        energy0 = kin[0] + strain[0]
        summary = {
            "method": sc.method,
            "scheme": sc.as_dict(),
            "nonlinear": s.nonlinear,
            "dt": s.dt,
            "t_end": s.t_end,
            "steps": s.n_steps,
            "rayleigh": list(s.rayleigh),
            "initial": "given" if given else s.initial,
            "factorizations": stepper.factorizations,
            "initial_factorizations": stepper.initial_factorizations,
            "energy": {"kinetic": kin[-1], "strain": strain[-1], "external_work": work[-1],
                       "damping_dissipation": dissip[-1], "initial": energy0},
            "complete": upto is None,
            "steps_done": n,
            "t_last": float(s.times[n]),
        }
        if upto is not None:
            summary["failure"] = failure
        if s.nonlinear:
            summary["oscillation"] = {"first_seen_t": self.oscillation, "max_indicator": self.oscillation_max,
                                      "limit": OSCILLATION_LIMIT, "steps": OSCILLATION_STEPS}
        if self.warnings:
            summary["warnings"] = list(self.warnings)
        if s.nonlinear:
            summary.update({"newton_iterations": int(iterations.sum()),
                            "newton_iterations_max": int(iterations.max()),
                            "initial_newton_iterations": stepper.initial_iterations, "newton": s.newton,
                            "internal_force_roundoff": self.sys.force_floor})
        if field_file:
            summary["field_file"] = field_file
            summary["field_steps"] = len(self.snapshots)
        extra = {"kinetic_energy": kin, "strain_energy": strain, "external_work": work,
                 "damping_dissipation": dissip}
        if s.nonlinear:
            extra["newton_iterations"] = iterations
        return AnalysisResult("transient", s.times[cut], "time", histories, summary, extra)

    def destroy(self) -> None:
        """Free the work vectors."""
        for vec in (self._du, self._f_mid, self._v_mid, self._Mv, self._Mv_new, self._Kv, self._Kv_new,
                    self._a_prev, self._a_diff):
            if vec is not None:
                vec.destroy()


def field_path(model: ReferenceModel, s: Settings) -> str:
    """Path of the XDMF file of the fields (u, v at the field steps).

    field_file (a relative one in the case file's folder), else <output>_fields.xdmf beside the
    result file, else <case>_fields.xdmf beside the case file.
    """
    if s.field_file:
        base = os.path.dirname(os.path.abspath(model.case.source))
        return s.field_file if os.path.isabs(s.field_file) else os.path.join(base, s.field_file)
    if model.output_path:
        return os.path.splitext(os.path.abspath(model.output_path))[0] + "_fields.xdmf"
    return os.path.splitext(os.path.abspath(model.case.source))[0] + "_fields.xdmf"


def write_fields(model: ReferenceModel, s: Settings, snapshots) -> str:
    """u and v at the chosen steps as XDMF (+ its .h5), staged so that the pair appears whole."""
    from core.files import staged_files

    path = field_path(model, s)
    h5 = os.path.splitext(path)[0] + ".h5"
    eb = model.eb
    entries = []
    for t, ua, va in snapshots:
        uf = eb.function("displacement")
        vf = eb.function("velocity")
        n = ua.size
        uf.x.array[:n] = ua
        vf.x.array[:n] = va
        uf.x.scatter_forward()
        vf.x.scatter_forward()
        entries.append((t, [uf, vf]))
    with staged_files([h5, path], model.comm) as (_, tmp_xdmf):
        dfx.write_xdmf(tmp_xdmf, eb.mesh, entries)
    return path
