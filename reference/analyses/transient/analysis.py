"""The transient analysis: ``integrate`` composes the system, the stepper and the recorder; ``run`` is its entry."""
from __future__ import annotations

from petsc4py import PETSc

from core.console import Meter, MeterLine
from core.errors import ConvergenceError
from reference.analyses.transient.options import Settings, parse_options
from reference.analyses.transient.recorder import Recorder
from reference.analyses.transient.stepper import Stepper
from reference.analyses.transient.system import TransientSystem
from reference.model import ReferenceModel
from reference.prescribed_motion import check_linear
from reference.results import AnalysisResult, IncompleteAnalysis


def integrate(model: ReferenceModel, s: Settings, u0: PETSc.Vec | None = None, v0: PETSc.Vec | None = None,
              extra_loads=(), progress=None) -> AnalysisResult:
    """Run the transient analysis with settings ``s``.

    u0, v0: optional initial displacement (m) and velocity (m/s) Vecs in the layout of
    ``model.eb.V`` (replace initial = "rest"/"static"; driven and held DOFs are reset to
    their prescribed values). The initial acceleration solves M a0 = f(0) − C v0 − f_int(u0)
    (Cᵀa0 = 0, driven DOFs at the prescribed acceleration); it is skipped when that
    right-hand side is exactly zero (at rest and unloaded) or the state is static.
    extra_loads: [(callable t -> scale, Vec of nodal forces in N)], dead loads added to the
    case's (e.g. a modal force M φ sin Ωt in a test).
    A step that does not converge raises :class:`reference.results.IncompleteAnalysis` (a
    ConvergenceError naming the step, its residual history, the scheme's ρ∞ and Δt and the fix)
    whose ``result`` holds the history up to the last converged step, marked incomplete.
    """
    say = progress or (lambda msg: None)
    case = model.case
    if case.prescribed and not s.nonlinear:
        check_linear(case.prescribed, s.times, case.source)
    sys = TransientSystem(model, s)
    for tf, vec in extra_loads:
        sys.add_dead_load(tf, vec)
    kind = "nonlinear (St. Venant-Kirchhoff)" if s.nonlinear else "linear"
    say(f"transient {kind}: {model.n_dofs} DOFs, {s.scheme.describe()}, dt = {s.dt:g} s, {s.n_steps} steps to "
        f"t = {s.t_end:g} s, {len(sys.C)} interface constraints, {len(sys.patches)} prescribed patch(es)")
    stepper = Stepper(sys, s, u0, v0, say)
    recorder = Recorder(model, sys, s)
    recorder.start(stepper.u, stepper.v)
    every = max(1, int(round(s.n_steps / 20)))
    given = u0 is not None or v0 is not None
    meter = Meter(s.n_steps, "steps")
    for n in range(s.n_steps):
        try:
            iterations = stepper.advance(n)
        except ConvergenceError as exc:
            # Keep what was computed: the history up to the last good step, marked incomplete.
            partial = recorder.result(stepper, given=given, upto=n, failure=str(exc))
            recorder.destroy()
            stepper.destroy()
            sys.destroy()
            raise IncompleteAnalysis(f"{exc} The history up to t = {s.times[n]:.6g} s ({n} of {s.n_steps} steps) "
                                     "is kept, marked incomplete (summary complete = false).", partial) from None
        recorder.record(n + 1, stepper, iterations)
        stepper.accept()
        if (n + 1) % every == 0 or n + 1 == s.n_steps:
            extra_msg = f", Newton {iterations} it, {stepper.factorizations} factorisations" if s.nonlinear else ""
            say(MeterLine(f"{meter.line(n + 1, 'transient')}; time {stepper.times[n + 1]:.4g}/{s.t_end:.4g} s"
                          f"{extra_msg}"))
    for w in recorder.warnings:
        say("warning: " + w)
    result = recorder.result(stepper, given=given)
    recorder.destroy()
    stepper.destroy()
    sys.destroy()
    return result


def run(model: ReferenceModel, progress=None) -> AnalysisResult:
    """The transient analysis of ``model``'s case: its [analysis] options parsed, then :func:`integrate`."""
    settings = parse_options(model.case.options, model.case.source)
    return integrate(model, settings, progress=progress)
