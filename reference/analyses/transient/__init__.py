"""Transient nodal reference: M a + C v + f_int(u) = f(t, u), implicit, fixed step.

Linear (f_int = K u, one factorisation of the effective matrix for the
whole run) or geometrically nonlinear (St. Venant–Kirchhoff f_int from
:mod:`reference.hyperelastic`, (modified) Newton every step). Newmark β-γ or
generalised-α (:mod:`reference.algebra.time_schemes`). Rayleigh damping
C = α M + β K; the nonlinear analysis's β term is its objective form, the SVK law of
the Green–Lagrange strain rate (:func:`reference.hyperelastic.viscous_residual_form`:
β K v at u = 0, zero on rigid velocities at any rotation).
Supports: Dirichlet patches and exact interface constraints Cᵀu = 0 (the
effective matrix is symmetric positive definite, so
:class:`reference.algebra.constrained.ConstrainedSystem` enforces them every step);
prescribed rigid motion of interface patches as time-dependent Dirichlet
values (:mod:`reference.prescribed_motion`).

The unknown of a step is u_{n+1}. Starting from the predictor
u* = u_n + Δt v_n + ½Δt² a_n, with the driven DOFs set to their prescribed
values g(t_{n+1}), each (Newton) correction solves

    J δ = −R(u),   Cᵀδ = 0,   δ = 0 on Dirichlet DOFs,
    J = c_M M + c_C C + c_K K_T(u)

with R the generalised-α residual of time_schemes' docstring, its
Dirichlet rows removed (those DOFs are known) and its component in span(C)
removed (the constraint reactions take it). Matrices M and K are assembled
without boundary conditions, so R couples the free DOFs to the driven ones
correctly (the lifting of the prescribed values is in R itself).

The package, one piece a module:

- ``options``: the [analysis] options (``type = "transient"``; defaults in ``OPTIONS``) parsed and
  validated into the frozen :class:`options.Settings` before any work;
- ``system``: :class:`system.TransientSystem`, the matrices, loads, driven DOFs, forces and energies;
- ``initial``: the state at t = 0 (rest, static or given) and the acceleration that balances it;
- ``stepper``: :class:`stepper.StepProblem`, R(u_{n+1}) of one step and its (modified) Newton
  correction, and :class:`stepper.Stepper`, which owns the state and advances it one step;
- ``recorder``: :class:`recorder.Recorder`, the per-step histories and the result (fields as XDMF);
- ``analysis``: :func:`analysis.integrate`, the loop that composes them, and ``run``.

The formulation beside these names: docs/transient.md.
"""

# The modules of this package (import them by name; nothing is imported here).
__all__ = ["analysis", "initial", "options", "recorder", "stepper", "system"]
