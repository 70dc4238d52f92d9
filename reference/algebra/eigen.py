"""One eigenproblem/eigensolver pair on SLEPc's EPS: what is solved, and how.

The split follows Firedrake's ``LinearEigenproblem`` / ``LinearEigensolver``:

* :class:`EigenProblem` is the mathematics: the operators A and B of A x = λ B x
  (B = None: the standard problem A x = λ x), the problem type (GHEP, GNHEP, HEP,
  NHEP), which eigenpairs are wanted (nearest a target, largest magnitude,
  smallest real...), the target and the spectral transformation's shift, the
  transformation ("sinvert": (A − σB)⁻¹B; "shift": B⁻¹A − σ), an optional custom
  inverse (a PETSc PC 'python' context such as
  :class:`reference.algebra.constrained.ConstrainedInverse`, which replaces the
  ST's linear solve, with the ST matrix mode "shell" where A − σB must never be
  formed), a deflation space and an initial space.
* :class:`EigenSolver` owns the EPS and runs one solve: settings from PETSc's
  options database under a prefix (``nomo_eigen_``, ``nomo_buckling_``...) with
  the caller's defaults set through :class:`reference.algebra.options.OptionsScope`
  and removed again after the solve, an optional progress line per iteration,
  and a convergence check that raises :class:`EigenConvergenceError` naming
  SLEPc's converged reason, the converged count, the iterations and the caller's
  fix. It returns the converged pairs in SLEPc's order; sorting, normalising and
  the residual, realness or constraint checks of a particular problem stay with
  the caller.

The set-up order is the one every eigen solve of nomo used before this module:
operators, problem type, EPS type, dimensions, tolerances, which pairs,
convergence test, target, then the ST (type, shift, matrix mode, KSP 'preonly'
and the Python PC of a custom inverse), deflation space, initial space, monitor;
then ``setFromOptions`` (so the options database overrides every explicit
setting), the custom inverse set again (``setFromOptions`` may reset the KSP/PC
from the database; the constrained solve must stay ours), and the solve.

PETSc and SLEPc only, no DOLFINx.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from petsc4py import PETSc
from slepc4py import SLEPc

from core.errors import ConvergenceError, InputError
from reference.algebra.options import OptionsScope, slepc_reason

__all__ = ["CONVERGENCE_TESTS", "MAT_MODES", "PROBLEM_TYPES", "TRANSFORMS", "WHICH", "EigenConvergenceError",
           "EigenPair", "EigenProblem", "EigenSolution", "EigenSolver"]

PROBLEM_TYPES = ("GHEP", "GNHEP", "HEP", "NHEP")
WHICH = ("target_real", "target_magnitude", "target_imaginary", "largest_magnitude", "smallest_magnitude",
         "largest_real", "smallest_real", "largest_imaginary", "smallest_imaginary")
TRANSFORMS = ("sinvert", "shift")
MAT_MODES = ("copy", "inplace", "shell")
CONVERGENCE_TESTS = ("abs", "rel", "norm")


class EigenConvergenceError(ConvergenceError):
    """The eigensolver stopped with fewer converged pairs than wanted.

    ``reason``: SLEPc's converged reason by name and number (e.g. 'DIVERGED_ITS (-1)');
    ``n_converged``, ``n_wanted``, ``iterations``: the counts; ``hint``: the caller's fix, in words.
    """

    def __init__(self, what: str, *, n_converged: int, n_wanted: int, iterations: int, reason: str, hint: str):
        self.n_converged = int(n_converged)
        self.n_wanted = int(n_wanted)
        self.iterations = int(iterations)
        self.reason = reason
        self.hint = hint
        super().__init__(f"{what} did not converge: {n_converged} of {n_wanted} pairs after {iterations} "
                         f"iterations (reason {reason}); {hint}")


@dataclass(frozen=True, eq=False)
class EigenProblem:
    """A x = λ B x: the operators, the problem type, the wanted pairs and the spectral transformation.

    A, B:          PETSc Mats of one layout (B None: the standard problem, type HEP or NHEP)
    problem_type:  "GHEP" (A, B symmetric, B positive (semi)definite), "GNHEP", "HEP" or "NHEP"
    which:         the wanted pairs: "target_real" (nearest the target on the real axis),
                   "largest_magnitude", "smallest_real"... (:data:`WHICH`)
    target:        the target (eigenvalue units); required for which = "target_*"
    shift:         the ST's shift σ; None: the target where there is one, else SLEPc's default (0)
    transform:     "sinvert" ((A − σB)⁻¹B: eigenvalues near σ come first) or "shift" (B⁻¹A − σ)
    inverse:       a PC 'python' context whose ``apply(pc, x, y)`` replaces the ST's linear solve
                   (e.g. a :class:`~reference.algebra.constrained.ConstrainedInverse`); the ST's KSP
                   is then 'preonly'
    mat_mode:      the ST's matrix mode ("copy", "inplace", "shell"); None: SLEPc's default. "shell"
                   where A − σB must not be formed (a custom inverse solves with it)
    deflation:     Vecs spanning a space the eigenvectors are kept orthogonal to (rigid-body modes)
    initial_space: Vecs to start the Krylov space from
    """

    A: PETSc.Mat
    B: PETSc.Mat | None = None
    problem_type: str = "GHEP"
    which: str = "target_real"
    target: float | None = None
    shift: float | None = None
    transform: str = "sinvert"
    inverse: object | None = None
    mat_mode: str | None = None
    deflation: tuple = field(default=(), repr=False)
    initial_space: tuple = field(default=(), repr=False)

    def __post_init__(self):
        for name, value, allowed in (("problem_type", self.problem_type, PROBLEM_TYPES),
                                     ("which", self.which, WHICH), ("transform", self.transform, TRANSFORMS)):
            if value not in allowed:
                raise InputError(f"eigenproblem: {name} = {value!r} must be one of {', '.join(allowed)}")
        if self.mat_mode is not None and self.mat_mode not in MAT_MODES:
            raise InputError(f"eigenproblem: mat_mode = {self.mat_mode!r} must be one of {', '.join(MAT_MODES)}")
        if self.which.startswith("target") and self.target is None:
            raise InputError(f"eigenproblem: which = {self.which!r} needs a target (e.g. target = 0.0)")
        if (self.B is None) != (self.problem_type in ("HEP", "NHEP")):
            raise InputError(f"eigenproblem: problem_type = {self.problem_type!r} "
                             + ("needs B (the generalised problem A x = λ B x)" if self.B is None else
                                "is a standard problem: give B = None, or GHEP / GNHEP"))
        object.__setattr__(self, "deflation", tuple(self.deflation))
        object.__setattr__(self, "initial_space", tuple(self.initial_space))

    @property
    def st_shift(self) -> float | None:
        """The shift σ given to the spectral transformation (the target where no shift is given)."""
        return self.shift if self.shift is not None else self.target


@dataclass(frozen=True, eq=False)
class EigenPair:
    """One converged pair of an :class:`EigenSolution`.

    ``value``: the eigenvalue as SLEPc returns it (a complex number); ``vector``: the eigenvector (its
    real part); ``imaginary``: the imaginary part's Vec, when asked for; ``error``: SLEPc's relative
    error ‖Ax − λBx‖/(|λ|‖x‖), when asked for.
    """

    value: complex
    vector: PETSc.Vec = field(repr=False)
    imaginary: PETSc.Vec | None = field(default=None, repr=False)
    error: float | None = None


@dataclass(frozen=True, eq=False)
class EigenSolution:
    """The converged pairs of one solve in SLEPc's order, with the solve's counts.

    ``tol`` is the EPS tolerance the solve ran with (after the options database).
    """

    pairs: list = field(repr=False)
    iterations: int
    n_converged: int
    tol: float
    max_it: int


class EigenSolver:
    """Owns the SLEPc EPS of one :class:`EigenProblem`; :meth:`solve` runs it for ``n`` pairs.

    prefix:       options prefix; every setting may be overridden in PETSc's options database
                  (PETSC_OPTIONS or ``-<prefix>eps_tol 1e-12``)
    defaults:     options set under ``prefix`` for the solve where the database has none, and removed
                  after it (None: no defaults)
    eps_type, tol, max_it, convergence:  explicit EPS settings ("krylovschur"; tolerance; iteration
                  limit; convergence test "rel", "abs" or "norm"), each None to leave SLEPc's default or
                  the database's value; the database overrides them too
    progress:     callable(str) for one line per iteration, or None
    label:        the solve's name in progress lines and convergence errors ("eigen", "buckling (...)")
    what, hint:   the convergence error reads "<what> did not converge: ... (reason ...); <hint>"
    """

    def __init__(self, problem: EigenProblem, n: int, *, prefix: str, defaults: dict | None = None,
                 eps_type: str | None = None, tol: float | None = None, max_it: int | None = None,
                 convergence: str | None = None, progress=None, label: str = "eigen",
                 what: str = "eigensolver", hint: str = ""):
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise InputError(f"eigen solve: number of pairs n = {n!r} must be a whole number >= 1")
        if convergence is not None and convergence not in CONVERGENCE_TESTS:
            raise InputError(f"eigen solve: convergence = {convergence!r} must be one of "
                             f"{', '.join(CONVERGENCE_TESTS)}")
        self.problem = problem
        self.n = int(n)
        self.prefix = prefix
        self.defaults = dict(defaults) if defaults is not None else None
        self.eps_type, self.tol, self.max_it, self.convergence = eps_type, tol, max_it, convergence
        self.progress = progress
        self.label, self.what, self.hint = label, what, hint
        self.eps = SLEPc.EPS().create(problem.A.getComm())

    # ------------------------------------------------------------ set-up
    def _set_up(self) -> None:
        """Everything before ``setFromOptions``, in the documented order."""
        p, eps = self.problem, self.eps
        eps.setOptionsPrefix(self.prefix)
        eps.setOperators(p.A, p.B)
        eps.setProblemType(getattr(SLEPc.EPS.ProblemType, p.problem_type))
        if self.eps_type is not None:
            eps.setType(self.eps_type)
        eps.setDimensions(nev=self.n)
        if self.tol is not None or self.max_it is not None:
            eps.setTolerances(self.tol, self.max_it)
        eps.setWhichEigenpairs(getattr(SLEPc.EPS.Which, p.which.upper()))
        if self.convergence is not None:
            eps.setConvergenceTest(getattr(SLEPc.EPS.Conv, self.convergence.upper()))
        if p.target is not None:
            eps.setTarget(p.target)
        st = eps.getST()
        st.setType(getattr(SLEPc.ST.Type, p.transform.upper()))
        if p.st_shift is not None:
            st.setShift(p.st_shift)
        if p.mat_mode is not None:
            st.setMatMode(getattr(SLEPc.ST.MatMode, p.mat_mode.upper()))
        if p.inverse is not None:
            st.getKSP().setType(PETSc.KSP.Type.PREONLY)
            self._set_inverse()
        if p.deflation:
            eps.setDeflationSpace(list(p.deflation))
        if p.initial_space:
            eps.setInitialSpace(list(p.initial_space))
        if self.progress is not None:
            progress, label, n = self.progress, self.label, self.n

            def monitor(eps_, its, nconv, eig, err):
                progress(f"{label}: iteration {its}, {min(nconv, n)}/{n} pairs converged")
            eps.setMonitor(monitor)

    def _set_inverse(self) -> None:
        pc = self.eps.getST().getKSP().getPC()
        pc.setType(PETSc.PC.Type.PYTHON)
        pc.setPythonContext(self.problem.inverse)

    # ------------------------------------------------------------ the solve
    def solve(self, *, errors: bool = False, imaginary: bool = False,
              vectors_like: PETSc.Mat | None = None) -> EigenSolution:
        """Set up, read the options database, solve, check convergence and return the converged pairs.

        errors:        also compute SLEPc's relative error of each pair (``EigenPair.error``)
        imaginary:     also return the imaginary part of each eigenvector (non-Hermitian problems)
        vectors_like:  the Mat whose right vectors hold the eigenvectors (default: A)

        Raises :class:`EigenConvergenceError` when fewer than ``n`` pairs converged. The defaults
        are in the options database from set-up to the end of the solve (a factorisation reads its
        options when SLEPc sets it up inside the solve) and removed after it, also on error.
        """
        scope = OptionsScope(self.prefix, self.defaults) if self.defaults is not None else None
        try:
            eps = self.eps
            self._set_up()
            eps.setFromOptions()
            if self.problem.inverse is not None:
                self._set_inverse()               # setFromOptions may reset the KSP/PC; ours must stay
            eps.solve()
            nconv, its = eps.getConverged(), eps.getIterationNumber()
            if nconv < self.n:
                raise EigenConvergenceError(self.what, n_converged=nconv, n_wanted=self.n, iterations=its,
                                            reason=slepc_reason(eps), hint=self.hint)
            tol, max_it = eps.getTolerances()
            like = vectors_like if vectors_like is not None else self.problem.A
            pairs = []
            for i in range(nconv):
                vr = like.createVecRight()
                vi = like.createVecRight() if imaginary else None
                value = eps.getEigenpair(i, vr, vi)
                err = eps.computeError(i, SLEPc.EPS.ErrorType.RELATIVE) if errors else None
                pairs.append(EigenPair(value, vr, vi, err))
            return EigenSolution(pairs, int(its), int(nconv), float(tol), int(max_it))
        finally:
            if scope is not None:
                scope.restore()                   # leave the options database as we found it

    def destroy(self) -> None:
        """Free the EPS (the problem's operators and vectors stay the caller's)."""
        self.eps.destroy()

    def __enter__(self) -> "EigenSolver":
        return self

    def __exit__(self, *exc) -> None:
        self.destroy()
