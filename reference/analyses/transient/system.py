"""The discrete system of the transient analysis: matrices, loads, driven DOFs, forces, energies.

M and K are assembled without boundary conditions, so a residual built from them couples the
free DOFs to the driven ones correctly; Dirichlet rows are zeroed where a residual or a matrix
is formed. Shared by the linear and the nonlinear (St. Venant–Kirchhoff) analysis.
"""
from __future__ import annotations

import math

import numpy as np
from petsc4py import PETSc

from reference import dolfinx_compat as dfx
from reference.analyses.transient.options import Settings
from reference.elasticity import assemble_mass, assemble_stiffness
from reference.model import ReferenceModel
from reference.prescribed_motion import PrescribedPatch


class TransientSystem:
    """Matrices, loads, driven DOFs and the residual of one time step (shared by linear and nonlinear)."""

    def __init__(self, model: ReferenceModel, s: Settings):
        self.model, self.s = model, s
        eb = model.eb
        self.V = eb.V
        case = model.case
        self.patches = [PrescribedPatch(eb, model.interfaces[p.interface], p, linear=not s.nonlinear)
                        for p in case.prescribed]
        self.bcs = list(model.dirichlet) + [bc for p in self.patches for bc in p.bcs]
        marker = self.new_vec()
        marker.set(1.0)
        dfx.set_bc(marker, self.bcs)
        fixed = marker.getArray(readonly=True) == 0.0
        r0, _ = marker.getOwnershipRange()
        self.fixed_rows = (np.nonzero(fixed)[0] + r0).astype(PETSc.IntType)
        self.n_fixed = model.comm.allreduce(int(fixed.sum()))
        marker.destroy()
        self.C = list(model.constraint_vecs)
        self._CtC_inv = (np.linalg.inv(np.array([[ci.dot(cj) for cj in self.C] for ci in self.C]))
                         if self.C else None)
        self.alpha_r, self.beta_r = s.rayleigh
        self.M = assemble_mass(eb, ())
        self.K = assemble_stiffness(eb, ()) if not s.nonlinear else None
        self.op = None
        self.visc = None
        self.force_floor = 0.0
        if s.nonlinear:
            from reference.hyperelastic import SVKOperator, ViscousOperator

            self.op = SVKOperator(eb, self.bcs)
            self.force_floor = self._internal_force_roundoff()
            if self.beta_r != 0.0:
                # β K v with the reference K is not objective: on a part turned by θ its rigid
                # velocity ω × (X + u) has a linear strain rate ~ωθ, so it damps rigid rotation.
                # The nonlinear analysis damps the Green–Lagrange strain rate instead (= β K v at u = 0).
                self.visc = ViscousOperator(eb, self.bcs)
        # Loads: B_j p_j (Dirichlet rows zero) with their time functions; followers turn with their patch.
        self.dead, self.followers = [], []
        fits = {}
        for ld in case.loads:
            vec = model.interfaces[ld.interface].load_vector(ld.vector6)
            self.zero_fixed(vec)
            if ld.follower and s.nonlinear:
                from reference.finite_motion import PatchFit

                if ld.interface not in fits:
                    fits[ld.interface] = PatchFit(eb, model.interfaces[ld.interface])
                self.followers.append((ld.time, fits[ld.interface], vec))
            else:
                self.dead.append((ld.time, vec))
        self._work = self.new_vec()
        self._work2 = self.new_vec()

    def _internal_force_roundoff(self) -> float:
        """‖f_int‖ (N) of a rigid rotation by 1 rad, which is zero in exact arithmetic.

        The SVK strain ½(FᵀF − I) loses the digits of I: its round-off is ~ε whatever the
        displacement, so ‖f_int‖ cannot be computed more accurately than this value and
        Newton's tolerance is kept above it (10 times, see ``residual_floor``).
        """
        from reference.prescribed_motion import rotation

        X = self.model.eb.owned_node_coordinates()
        n_all = self.model.comm.allreduce(X.shape[0])
        c = self.model.comm.allreduce(X.sum(axis=0)) / max(n_all, 1)
        R = rotation(np.ones(3) / math.sqrt(3.0), 1.0)
        u = self.new_vec()
        u.setArray(((X - c) @ (R - np.eye(3)).T).ravel())
        f = self.op.internal_force(u)
        floor = f.norm()
        u.destroy()
        f.destroy()
        return float(floor)

    def residual_floor(self, u: PETSc.Vec, a_inf: float) -> float:
        """Round-off level of ‖R(u)‖ (N) for a Jacobian of ∞-norm ``a_inf`` (N/m).

        Two sources: the strain round-off (10 × force_floor, independent of u), and the
        cancellation of terms of size ‖J‖‖u‖ (element forces, and inertia forces built from
        differences of displacements divided by βΔt²) down to the net residual:
        4 ε ‖J‖∞ ‖u‖∞ as in reference.algebra.newton / nonlinear_static.
        """
        return max(10.0 * self.force_floor, 4.0 * np.finfo(float).eps * a_inf * u.norm(PETSc.NormType.INFINITY))

    # -------------------------------------------------------- vectors
    def new_vec(self) -> PETSc.Vec:
        """A zeroed PETSc Vec in the layout of the displacement space."""
        return dfx.new_petsc_vec(self.V)

    def zero_fixed(self, vec: PETSc.Vec) -> None:
        """Zero the entries of Dirichlet (held and driven) DOFs."""
        if self.bcs:
            dfx.set_bc(vec, self.bcs)

    def remove_reactions(self, r: PETSc.Vec) -> None:
        """r − C (CᵀC)⁻¹ Cᵀ r: the part of a residual the constraint reactions take away."""
        if self.C:
            mu = self._CtC_inv @ np.array([c.dot(r) for c in self.C])
            for mj, c in zip(mu, self.C):
                r.axpy(-float(mj), c)

    def prescribe(self, t: float, u: PETSc.Vec) -> None:
        """Set the driven DOFs of u to g(t)."""
        for p in self.patches:
            p.displacement(t, u)

    def prescribed_rates(self, t: float, vel: PETSc.Vec, acc: PETSc.Vec) -> None:
        """Set the driven DOFs of vel and acc to ġ(t) (m/s) and g̈(t) (m/s²), forward differences with step dt/20."""
        h = self.s.dt / 20.0
        for p in self.patches:
            p.rates(t, h, vel, acc)

    # -------------------------------------------------------- forces (N)
    def add_dead_load(self, time_function, vec: PETSc.Vec) -> None:
        """Add a dead load ``time_function(t) · vec`` (nodal forces in N; a copy, Dirichlet rows zeroed)."""
        vec = vec.copy()
        self.zero_fixed(vec)
        self.dead.append((time_function, vec))

    def external_force(self, t: float, u: PETSc.Vec, out: PETSc.Vec) -> PETSc.Vec:
        """f(t, u) = Σ time_j(t) B_j p_j, follower loads turned by their patch's finite rotation."""
        out.zeroEntries()
        for tf, vec in self.dead:
            a = tf(t)
            if a != 0.0:
                out.axpy(a, vec)
        if self.followers:
            from reference.finite_motion import rotate_nodal

            for tf, fit_obj, vec in self.followers:
                a = tf(t)
                if a != 0.0:
                    rotate_nodal(vec, fit_obj.fit(u).R, self._work2)
                    self.zero_fixed(self._work2)
                    out.axpy(a, self._work2)
        return out

    def internal_force(self, u: PETSc.Vec, out: PETSc.Vec) -> PETSc.Vec:
        """K u (linear) or the SVK internal force (N); rows of Dirichlet DOFs zero."""
        if self.op is not None:
            return self.op.internal_force(u, out)
        self.K.mult(u, out)
        self.zero_fixed(out)
        return out

    def stiffness_damping(self, u: PETSc.Vec, v: PETSc.Vec, out: PETSc.Vec) -> PETSc.Vec:
        """The stiffness-proportional damping force per unit β (N/s), all rows: K v (linear), or
        ∫ F S_v : ∇w dx with S_v the SVK law of the Green–Lagrange strain rate (nonlinear; = K v at
        u = 0, zero on rigid velocities at any rotation: reference.hyperelastic.viscous_residual_form)."""
        if self.visc is not None:
            return self.visc.force(u, v, out)
        if self.K is None:
            out.zeroEntries()
            return out
        self.K.mult(v, out)
        return out

    def damping_force(self, v: PETSc.Vec, out: PETSc.Vec, u: PETSc.Vec | None = None) -> PETSc.Vec:
        """C v = α M v + β (K v, or its objective form at u when nonlinear) (N), all rows."""
        out.zeroEntries()
        if self.alpha_r != 0.0:
            self.M.mult(v, self._work2)
            out.axpy(self.alpha_r, self._work2)
        if self.beta_r != 0.0:
            if self.visc is not None and u is None:
                raise ValueError("damping_force: the nonlinear analysis's damping needs the displacement u")
            self.stiffness_damping(u, v, self._work2)
            out.axpy(self.beta_r, self._work2)
        return out

    # -------------------------------------------------------- energies (J)
    def kinetic_energy(self, v: PETSc.Vec) -> float:
        """½ vᵀM v (J) of a velocity v (m/s)."""
        self.M.mult(v, self._work2)
        return 0.5 * self._work2.dot(v)

    def strain_energy(self, u: PETSc.Vec) -> float:
        """Strain energy (J) of u: ½ uᵀK u (linear) or the St. Venant–Kirchhoff energy."""
        if self.op is not None:
            return self.op.energy(u)
        self.K.mult(u, self._work2)
        return 0.5 * self._work2.dot(u)

    # -------------------------------------------------------- matrices
    def _finish(self, A: PETSc.Mat, diagonal: float) -> PETSc.Mat:
        """Dirichlet rows and columns of A replaced by ``diagonal`` on the diagonal; marked symmetric."""
        if self.n_fixed:
            A.zeroRowsColumns(self.fixed_rows, diag=diagonal)
        A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
        return A

    def combination(self, cm: float, ck: float, diagonal: float) -> PETSc.Mat:
        """cm M + ck K with Dirichlet rows/columns of ``diagonal`` (a new matrix)."""
        if self.K is not None and ck != 0.0:
            A = self.K.duplicate(copy=True)
            A.scale(ck)
            A.axpy(cm, self.M, structure=PETSc.Mat.Structure.SUBSET_NONZERO_PATTERN)
        else:
            A = self.M.duplicate(copy=True)
            A.scale(cm)
        return self._finish(A, diagonal)

    def destroy(self):
        """Free M and K."""
        for A in (self.M, self.K):
            if A is not None:
                A.destroy()

