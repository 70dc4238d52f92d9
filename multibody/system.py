"""A multibody system: bodies, joints, force elements, events, gravity; its layout and its equations.

Formulation (docs/multibody.md): redundant coordinates — every body has its
own floating frame (r, p) and modal coordinates q — with the joints as
holonomic constraints g(x, t) = 0 and Lagrange multipliers λ. Trees and
closed loops are the same thing here. The equations are the index-3 DAE

    M(x) ẇ + h(x, w) + K q + D q̇ − f(t, x, w) + G(x)ᵀ λ = 0,     g(x, t) = 0,

with G = ∂g/∂x in the velocity directions (δg = G δw). The system owns the
layout: bodies of equal size and effects form a BodyGroup whose x and w
blocks are contiguous; markers of a group are evaluated together; joints of
one class between the same groups are evaluated together.

Only effects that are switched on are evaluated: gravity (``gravity=None``:
off), structural damping and geometric stiffening per body, flexibility per
body (a body built with flexible=False has no modal coordinates).
"""
from __future__ import annotations

from collections import OrderedDict

import numpy as np

from core.errors import ConvergenceError, InputError
from multibody.bodies import Body, Ground, Marker
from multibody.dynamics import BodyGroup
from multibody.joints import Joint, RevoluteJoint
from multibody.markers import MarkerSet
from multibody.rotations import matrix_to_quaternion, quaternion_exp, quaternion_multiply, quaternion_to_matrix
from multibody.state import State


class _JointBatch:
    """Joints of one class between the same two groups (−1: ground)."""

    def __init__(self, cls, joints, g1: int, g2: int):
        self.cls, self.joints, self.g1, self.g2 = cls, list(joints), g1, g2
        self.ne = cls.n_equations
        self.k = len(self.joints)
        self.revolute = False          # set by System._build_constraints: revolute joints force elements read


class _InterfacePlan:
    """Where the interface loads of one constraint set come from (System._interface_plan)."""

    def __init__(self):
        self.keys: list = []             # slot -> (body name, interface)
        self.touched: set = set()        # slots some joint side or force element loads
        self.joint_sides: list = []      # (batch, side, joints on an interface (k,), their slots (k,), unique)
        self.force_slots: dict = {}      # id(force) -> slot per marker_loads entry (-1: not an interface)
        self.force_scatter: dict = {}    # entry counts per force -> (n_slots + 1, entries) 0/1 matrix
        self.name_flat: dict = {}        # body name -> index into the bodies of all groups, in group order
        self._bodies = None

    def slot_bodies(self) -> np.ndarray:
        """The flat body index of every slot (n_slots,)."""
        if self._bodies is None or len(self._bodies) != len(self.keys):
            self._bodies = np.array([self.name_flat[k[0]] for k in self.keys], dtype=int)
        return self._bodies


class System:
    """Bodies, joints, force elements, events and gravity (m/s², inertial; None: off)."""

    def __init__(self, bodies=(), joints=(), forces=(), events=(), gravity=None, ground: Ground | None = None):
        self.ground = ground or Ground()
        self.bodies: list[Body] = []
        self.joints: list[Joint] = []
        self.forces: list = []
        self.events: list = []
        self.gravity = None if gravity is None else np.asarray(gravity, dtype=float).reshape(3)
        self._initial: dict = {}
        self._outputs_markers: list[Marker] = []
        self.angle_memory: dict = {}
        self._tracked_angles: dict = {}
        self.assembled = False
        for b in bodies:
            self.add_body(b)
        for j in joints:
            self.add_joint(j)
        for f in forces:
            self.add_force(f)
        for e in events:
            self.add_event(e)

    # ================================================================ building
    def add_body(self, body: Body) -> Body:
        """Add a body (its name must be unique); returns it."""
        if not isinstance(body, Body):
            raise InputError(f"add_body: {body!r} is not a Body (use rigid_body(...) or flexible_body(...))")
        if any(b.name == body.name for b in self.bodies):
            raise InputError(f"body name '{body.name}' is used twice; names must be unique")
        self.bodies.append(body)
        self.assembled = False
        return body

    def add_joint(self, joint: Joint) -> Joint:
        """Add a joint (its name must be unique); returns it."""
        if not isinstance(joint, Joint):
            raise InputError(f"add_joint: {joint!r} is not a Joint")
        if any(j.name == joint.name for j in self.joints):
            raise InputError(f"joint name '{joint.name}' is used twice; names must be unique")
        self.joints.append(joint)
        self.assembled = False
        return joint

    def add_force(self, force):
        """Add a force element (an object with ``markers`` and ``evaluate``; multibody/forces.py); returns it."""
        if not (hasattr(force, "evaluate") and hasattr(force, "markers")):
            raise InputError(f"add_force: {force!r} is not a force element (needs name, markers and "
                             "evaluate(t, state); multibody/forces.py)")
        self.forces.append(force)
        self.assembled = False
        return force

    def add_event(self, event):
        """Add an event (multibody.events.Event); returns it."""
        self.events.append(event)
        return event

    def add_output_marker(self, marker: Marker) -> Marker:
        """Register a marker read by outputs, so its kinematics are computed with the others."""
        self._outputs_markers.append(marker)
        self.assembled = False
        return marker

    def body(self, body) -> Body:
        """The body of this system given as a Body or by name."""
        if isinstance(body, Body):
            if not any(b is body for b in self.bodies):
                raise InputError(f"body '{body.name}' is not part of this system")
            return body
        for b in self.bodies:
            if b.name == body:
                return b
        raise InputError(f"no body '{body}' (bodies: {', '.join(b.name for b in self.bodies) or 'none'})")

    def set_initial(self, body, position=None, orientation=None, velocity=None, angular_velocity=None,
                    q=None, qdot=None, angular_velocity_frame: str = "inertial") -> None:
        """Initial state of a body (default: at rest at the origin, axes aligned, undeformed).

        position (m), velocity (m/s): the frame origin, inertial; orientation: a rotation matrix (body -> inertial)
        or a unit quaternion (p0, p1, p2, p3); angular_velocity (rad/s) in ``angular_velocity_frame``
        ("inertial" or "body"); q, qdot: modal coordinates and rates (m,).
        """
        b = self.body(body)
        if angular_velocity_frame not in ("inertial", "body"):
            raise InputError(f"set_initial('{b.name}'): angular_velocity_frame = {angular_velocity_frame!r}: give "
                             "\"inertial\" or \"body\"")
        d = self._initial.setdefault(b.name, {})
        for key, val in (("position", position), ("orientation", orientation), ("velocity", velocity),
                         ("angular_velocity", angular_velocity), ("q", q), ("qdot", qdot)):
            if val is not None:
                d[key] = np.asarray(val, dtype=float)
        d["angular_velocity_frame"] = angular_velocity_frame
        self.assembled = False

    # ================================================================ assembly
    def assemble(self) -> None:
        """Layout, groups, marker sets and joint batches; joint frames from the initial configuration."""
        if not self.bodies:
            raise InputError("the system has no bodies")
        groups: "OrderedDict[tuple, list]" = OrderedDict()
        for b in self.bodies:
            groups.setdefault((b.n_modes, bool(b.damping), b.second_order is not None), []).append(b)
        self.groups: list[BodyGroup] = []
        self.body_location: dict = {}
        xo = wo = 0
        for key, bodies in groups.items():
            g = BodyGroup(bodies, xo, wo, self.gravity)
            for i, b in enumerate(bodies):
                self.body_location[id(b)] = (len(self.groups), i)
            self.groups.append(g)
            xo, wo = g.x_slice.stop, g.w_slice.stop
        self.n_x, self.n_w = xo, wo
        self.kgeo_bodies = [b for b in self.bodies if b.geometric_stiffening is not None]
        for j in self.joints:
            for mk in j.markers:
                self._check_marker(mk, f"joint '{j.name}'")
        for f in self.forces:
            for mk in f.markers:
                self._check_marker(mk, f"force element '{getattr(f, 'name', f)}'")
        # markers per group
        per_group: list[list] = [[] for _ in self.groups]
        seen = set()
        for mk in [m for j in self.joints for m in j.markers] + [m for f in self.forces for m in f.markers] \
                + self._outputs_markers:
            if mk.body is None:
                continue
            key = (mk.body.name, mk.name)
            if key in seen:
                continue
            seen.add(key)
            per_group[self.body_location[id(mk.body)][0]].append(mk)
        self._marker_index: dict = {}
        for gi, (g, mks) in enumerate(zip(self.groups, per_group)):
            g.markers = MarkerSet(g, mks)
            for k, mk in enumerate(mks):
                self._marker_index[(mk.body.name, mk.name)] = (gi, k)
        self._scales = self._newton_scales()
        self.x0, self.w0 = self._initial_arrays()
        self._build_constraints()
        state = State(self, 0.0, self.x0, self.w0)
        for j in self.joints:
            if not j.frames_defined:
                j.define_frames(state.marker(j.marker1).orientation, state.marker(j.marker2).orientation)
        self._refresh_batch_frames()
        self.assembled = True
        self.initialise_forces(State(self, 0.0, self.x0, self.w0))

    def initialise_forces(self, state: State) -> None:
        """Let force elements read the assembled state (free lengths, initial angles): at assembly and again
        after the integrator has closed the joints (elements that measure their reference then re-measure)."""
        for f in self.forces:
            init = getattr(f, "initialise", None)
            if init is not None:
                init(state)

    def _check_marker(self, mk, where) -> None:
        if not isinstance(mk, Marker):
            raise InputError(f"{where}: {mk!r} is not a marker")
        if mk.body is not None:
            self.body(mk.body)
            if mk.name not in mk.body.markers:
                raise InputError(f"{where}: body '{mk.body.name}' has no marker '{mk.name}'")

    def _build_constraints(self) -> None:
        """Rows of the active joints and their batches (called again when an event switches a joint)."""
        active = [j for j in self.joints if j.active]
        self.active_joints = active
        self.joint_rows: dict = {}
        row = 0
        for j in active:
            self.joint_rows[id(j)] = np.arange(row, row + j.n_equations)
            row += j.n_equations
        self.n_c = row
        batches: "OrderedDict[tuple, list]" = OrderedDict()
        read = {id(getattr(f, a)) for f in self.forces for a in ("joint", "joint1", "joint2")
                if getattr(f, a, None) is not None}
        for j in active:
            g1 = -1 if j.marker1.body is None else self.body_location[id(j.marker1.body)][0]
            g2 = -1 if j.marker2.body is None else self.body_location[id(j.marker2.body)][0]
            batches.setdefault((type(j), g1, g2), []).append(j)
        self.batches = []
        self._iface_plan = None
        for (cls, g1, g2), js in batches.items():
            bt = _JointBatch(cls, js, g1, g2)
            # the batch's angles, rates and axis rows are set in the evaluation only where force elements read
            # them (springs, pulley loops, latches); elsewhere they cost more than the lazy per-joint path
            bt.revolute = issubclass(cls, RevoluteJoint) and any(id(j) in read for j in js)
            bt.rows = np.array([self.joint_rows[id(j)] for j in js]).reshape(bt.k, bt.ne)
            for side, gi, attr in ((1, g1, "marker1"), (2, g2, "marker2")):
                mks = [getattr(j, attr) for j in js]
                if gi < 0:
                    setattr(bt, f"p{side}", np.array([m.point for m in mks]).reshape(bt.k, 3))
                    setattr(bt, f"Q{side}", np.array([m.orientation for m in mks]).reshape(bt.k, 3, 3))
                    setattr(bt, f"idx{side}", None)
                    setattr(bt, f"cols{side}", None)
                else:
                    idx = np.array([self._marker_index[(m.body.name, m.name)][1] for m in mks], dtype=int)
                    setattr(bt, f"idx{side}", idx)
                    setattr(bt, f"cols{side}", self.groups[gi].markers.columns[idx])
            self.batches.append(bt)
        self._refresh_batch_frames()

    def _refresh_batch_frames(self) -> None:
        for bt in self.batches:
            bt.R1 = np.array([j.frame1 for j in bt.joints]).reshape(bt.k, 3, 3)
            bt.R2 = np.array([j.frame2 for j in bt.joints]).reshape(bt.k, 3, 3)
            # ground sides: constant joint frames
            bt.F1 = bt.Q1 @ bt.R1 if bt.g1 < 0 else None
            bt.F2 = bt.Q2 @ bt.R2 if bt.g2 < 0 else None

    def refresh_constraints(self) -> bool:
        """Rebuild the constraint rows if a joint was switched (joint.active) since; True if the set changed."""
        active = [j for j in self.joints if j.active]
        changed = [id(j) for j in active] != [id(j) for j in self.active_joints]
        if changed:
            self._build_constraints()
        else:
            self._refresh_batch_frames()
        return changed

    def _initial_arrays(self):
        x = np.zeros(self.n_x)
        w = np.zeros(self.n_w)
        for b in self.bodies:
            gi, i = self.body_location[id(b)]
            g = self.groups[gi]
            xb, wb = g.x_blocks(x)[i], g.w_blocks(w)[i]
            d = self._initial.get(b.name, {})
            xb[3] = 1.0
            if "position" in d:
                xb[0:3] = self._vec(d["position"], 3, b, "position")
            if "orientation" in d:
                o = d["orientation"]
                if o.shape == (3, 3):
                    if not (np.allclose(o.T @ o, np.eye(3), atol=1e-9) and np.linalg.det(o) > 0):
                        raise InputError(f"set_initial('{b.name}'): orientation is not a rotation matrix")
                    xb[3:7] = matrix_to_quaternion(o)
                elif o.shape == (4,) and abs(np.linalg.norm(o) - 1.0) < 1e-9:
                    xb[3:7] = o / np.linalg.norm(o)
                else:
                    raise InputError(f"set_initial('{b.name}'): orientation must be a 3 × 3 rotation matrix or a "
                                     f"unit quaternion (p0, p1, p2, p3); got shape {o.shape}")
            A = quaternion_to_matrix(xb[3:7])
            if "velocity" in d:
                wb[0:3] = self._vec(d["velocity"], 3, b, "velocity")
            if "angular_velocity" in d:
                om = self._vec(d["angular_velocity"], 3, b, "angular_velocity")
                wb[3:6] = om if d.get("angular_velocity_frame") == "body" else A.T @ om
            m = b.n_modes
            if "q" in d:
                xb[7:] = self._vec(d["q"], m, b, "q")
            if "qdot" in d:
                wb[6:] = self._vec(d["qdot"], m, b, "qdot")
        return x, w

    @staticmethod
    def _vec(v, n, b, what):
        v = np.asarray(v, dtype=float).reshape(-1)
        if v.shape != (n,):
            raise InputError(f"set_initial('{b.name}'): {what} has {v.size} values, the body needs {n}")
        return v

    def _newton_scales(self) -> np.ndarray:
        """Per velocity DOF, the size of a configuration change the Newton tolerance is relative to.

        Translations: the largest body size (m); rotations: 1 rad; modal coordinate j of body b:
        size_b · sqrt(m_b / M_qq,jj) (the q of a deformation of the body's size).
        """
        L = max(b.size for b in self.bodies)
        s = np.empty(self.n_w)
        for g in self.groups:
            sb = g.w_blocks(s)
            sb[:, 0:3] = L
            sb[:, 3:6] = 1.0
            for i, b in enumerate(g.bodies):
                if g.m:
                    sb[i, 6:] = b.size * np.sqrt(b.inertia.mass / np.diag(b.inertia.modal_mass))
        return s

    @property
    def length_scale(self) -> float:
        """The largest body size (m): the length the constraint tolerances are relative to."""
        return max(b.size for b in self.bodies)

    # ================================================================ locations
    def marker_location(self, marker):
        """(group index, index in the group's marker set or None when the marker is not registered)."""
        gi = self.body_location[id(marker.body)][0]
        return gi, self._marker_index.get((marker.body.name, marker.name), (gi, None))[1]

    def single_marker(self, marker, x, A):
        """(p (1, 3), Q (1, 3, 3), J (1, 6, n)) of one marker at x, with A (nb, 3, 3) of its body's group."""
        gi = self.body_location[id(marker.body)][0]
        return MarkerSet(self.groups[gi], [marker]).evaluate(x, A)

    def marker_columns(self, marker):
        """Indices into w (6 + m,) of the velocity block of the marker's body."""
        gi, i = self.body_location[id(marker.body)]
        g = self.groups[gi]
        return g.w_slice.start + i * g.n + np.arange(g.n)

    def body_slices(self, body) -> tuple[slice, slice]:
        """(x slice, w slice) of a body: x = (r, p, q), w = (v, ω, q̇)."""
        gi, i = self.body_location[id(self.body(body))]
        g = self.groups[gi]
        x0 = g.x_slice.start + i * g.nx
        w0 = g.w_slice.start + i * g.n
        return slice(x0, x0 + g.nx), slice(w0, w0 + g.n)

    # ================================================================ configuration
    def advance(self, x: np.ndarray, dx: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """x ∘ exp(dx): r + dr, p ⊗ exp(dθ) (body-frame rotation increment), q + dq; dx in w layout."""
        out = np.empty_like(x) if out is None else out
        for g in self.groups:
            xb, ob = g.x_blocks(x), g.x_blocks(out)
            db = g.w_blocks(dx)
            ob[:, 0:3] = xb[:, 0:3] + db[:, 0:3]
            p = quaternion_multiply(xb[:, 3:7], quaternion_exp(db[:, 3:6]))
            ob[:, 3:7] = p / np.sqrt(np.sum(p * p, axis=1))[:, None]
            if g.m:
                ob[:, 7:] = xb[:, 7:] + db[:, 6:]
        return out

    def kinematics(self, x: np.ndarray, copy: bool = False):
        """Per group A (nb, 3, 3) and marker kinematics (p, Q, J = [Jp; Jr]) at x."""
        A_list, mk_list = [], []
        for g in self.groups:
            A = quaternion_to_matrix(g.x_blocks(x)[:, 3:7])
            A_list.append(A)
            out = g.markers.evaluate(x, A) if len(g.markers) else None
            if copy and out is not None:
                out = tuple(a.copy() for a in out)
            mk_list.append(out)
        return A_list, mk_list

    # ================================================================ equations
    def evaluate(self, t: float, x, w, wd, lam, res: np.ndarray, G: np.ndarray, state: State | None = None,
                 want_reactions: bool = False):
        """Residual of the equations of motion and constraints at (t, x, w, ẇ, λ).

        res (n_w + n_c,): res[:n_w] = M ẇ + h + K q + D q̇ − f + Gᵀλ, res[n_w:] = g(x, t).
        G (n_c, n_w) is overwritten in its nonzero blocks (allocate it zero once).
        Returns (state, [M per group], {body name: K_geo (m, m)} of the bodies with geometric stiffening).
        """
        nw = self.n_w
        rw = res[:nw]
        A_list, M_list, mk_list = [], [], []
        for g in self.groups:
            A, M = g.evaluate(x, w, wd, rw)
            A_list.append(A)
            M_list.append(M)
            mk_list.append(g.markers.evaluate(x, A) if len(g.markers) else None)
        if state is None:
            state = State(self, t, x, w, wd, lam)
        else:
            state.t, state.x, state.w, state.wd, state.lam = t, x, w, wd, lam
        state._set_kinematics(A_list, mk_list)
        rc = res[nw:]
        coeffs = [] if (want_reactions or self.kgeo_bodies) else None
        for bt in self.batches:
            P1, F1, J1 = self._side(bt, 1, mk_list)
            P2, F2, J2 = self._side(bt, 2, mk_list)
            g, c1, c2 = bt.cls.batch_equations(bt.joints, t, P1, F1, P2, F2)
            rc[bt.rows] = g
            if J1 is not None:
                G[bt.rows[:, :, None], bt.cols1[:, None, :]] = c1 @ J1
            if J2 is not None:
                G[bt.rows[:, :, None], bt.cols2[:, None, :]] = c2 @ J2
            if bt.revolute:            # the angles, rates and axis rows its force elements and events read
                state._set_revolute_batch(bt.joints, P1, F1, J1, bt.cols1, P2, F2, J2, bt.cols2)
            if coeffs is not None:
                coeffs.append((bt, c1, c2))
        for f in self.forces:          # after the joints: they read the revolute joints' angles set there
            rw -= f.evaluate(t, state)
        if self.n_c:
            rw += lam @ G
        kgeo = {}
        if self.kgeo_bodies:
            kgeo = self._geometric_stiffening(t, state, lam, coeffs, A_list, rw)
        for g in self.groups:        # model C: the tangent of K2, K3 joins the iteration matrix like K_geo
            if g.second_order:
                for i, b in enumerate(g.bodies):
                    kgeo[b.name] = kgeo[b.name] + g.tangent[i] if b.name in kgeo else g.tangent[i]
        self._last_coeffs = coeffs
        return state, M_list, kgeo

    @staticmethod
    def _side(bt, side, mk_list):
        """(p (k, 3), joint frames F (k, 3, 3), J (k, 6, n) or None) of one side of a joint batch."""
        if side == 1:
            gi, R, idx = bt.g1, bt.R1, bt.idx1
            if gi < 0:
                return bt.p1, bt.F1, None
        else:
            gi, R, idx = bt.g2, bt.R2, bt.idx2
            if gi < 0:
                return bt.p2, bt.F2, None
        p, Q, J = mk_list[gi]
        return p[idx], Q[idx] @ R, J[idx]

    def constraints(self, t: float, x: np.ndarray, with_jacobian: bool = True, kinematics=None):
        """(g (n_c,), G (n_c, n_w)) at (t, x); ``kinematics``: (A_list, marker kinematics) of x if known
        (State.kinematics()), else computed."""
        _, mk_list = self.kinematics(x) if kinematics is None else kinematics
        g_all = np.zeros(self.n_c)
        G = np.zeros((self.n_c, self.n_w))
        for bt in self.batches:
            P1, F1, J1 = self._side(bt, 1, mk_list)
            P2, F2, J2 = self._side(bt, 2, mk_list)
            g, c1, c2 = bt.cls.batch_equations(bt.joints, t, P1, F1, P2, F2)
            g_all[bt.rows] = g
            if with_jacobian:
                if J1 is not None:
                    G[bt.rows[:, :, None], bt.cols1[:, None, :]] = c1 @ J1
                if J2 is not None:
                    G[bt.rows[:, :, None], bt.cols2[:, None, :]] = c2 @ J2
        return g_all, G

    def mass_matrix(self, x: np.ndarray) -> np.ndarray:
        """Block-diagonal M (n_w, n_w) at x."""
        M = np.zeros((self.n_w, self.n_w))
        for g in self.groups:
            _, Mg = g.mass_matrices(x)
            for i in range(g.nb):
                s = g.w_slice.start + i * g.n
                M[s:s + g.n, s:s + g.n] = Mg[i]
        return M

    # ================================================================ reactions, geometric stiffening
    def joint_reactions(self, state: State) -> dict:
        """{joint name: (F1, M1, F2, M2)}: inertial force (N) and moment (N·m) on each side at its marker."""
        res = np.zeros(self.n_w + self.n_c)
        G = np.zeros((self.n_c, self.n_w))
        self.evaluate(state.t, state.x, state.w, state.wd, state.lam, res, G, want_reactions=True)
        return self._reactions_from(self._last_coeffs, state.lam)

    def _reactions_from(self, coeffs, lam) -> dict:
        out = {}
        for bt, c1, c2 in coeffs:
            L = lam[bt.rows]                                      # (k, ne)
            r1 = -np.einsum("kei,ke->ki", c1, L)
            r2 = -np.einsum("kei,ke->ki", c2, L)
            for i, j in enumerate(bt.joints):
                out[j.name] = (r1[i, 0:3], r1[i, 3:6], r2[i, 0:3], r2[i, 3:6])
        return out

    def interface_loads(self, state: State, coeffs=None) -> dict:
        """{body name: {interface: (6,) F, M body frame}} from joint reactions and force elements' marker_loads."""
        plan = self._interface_plan()
        acc = self._interface_load_array(state, self._last_coeffs if coeffs is None else coeffs)
        out: dict = {}
        for s, (bname, iface) in enumerate(plan.keys):
            if s in plan.touched:
                out.setdefault(bname, {})[iface] = acc[s].copy()
        return out

    def _interface_plan(self):
        """The interface slots of this layout: every (body, interface) a joint or force element loads.

        Built once per constraint set (cleared by _build_constraints): per joint-batch side the joints
        on an interface and their slots, per force element the slots of its marker_loads entries (in
        the order it returns them), per slot the flat body index for its rotation.
        """
        plan = self.__dict__.get("_iface_plan")
        if plan is not None:
            return plan
        plan = _InterfacePlan()
        slot = {}

        def slot_of(key):
            if key is None:
                return -1
            if key not in slot:
                slot[key] = len(plan.keys)
                plan.keys.append(key)
            return slot[key]

        for bt in self.batches:
            for side in (1, 2):
                keys = self._batch_interfaces(bt, side)
                sel = [i for i, k in enumerate(keys) if k is not None]
                slots = [slot_of(keys[i]) for i in sel]
                plan.touched.update(slots)
                plan.joint_sides.append((bt, side, np.array(sel, dtype=int), np.array(slots, dtype=int),
                                         len(set(slots)) == len(slots)))
        plan.slot_of = slot_of
        plan.interface_key = self._interface_key
        # interfaces a geometric-stiffening body reads get a slot even if nothing loads them yet
        for b in self.kgeo_bodies:
            for iface in b.geometric_stiffening.interfaces:
                slot_of((b.name, iface))
        offsets = np.cumsum([0] + [g.nb for g in self.groups])
        plan.name_flat = {b.name: int(offsets[gi] + i) for b in self.bodies for gi, i in [self.body_location[id(b)]]}
        self._iface_plan = plan
        return plan

    def _interface_load_array(self, state: State, coeffs) -> np.ndarray:
        """(n_slots + 1, 6) body-frame F, M at every interface slot of _interface_plan (the last row: zero).

        The joint reactions come from the coefficients of the evaluation (``coeffs``, aligned with the
        batches); the force elements' marker_loads are read from ``state`` (they share its memo). The
        inertial sums are rotated into the body frames once, all slots together.
        """
        plan = self._interface_plan()
        t = state.t
        entries = []
        for f in self.forces:
            ml = getattr(f, "marker_loads", None)
            if ml is None:
                continue
            loads = ml(t, state)
            slots = plan.force_slots.get(id(f))
            if slots is None or len(slots) != len(loads):
                slots = [plan.slot_of(plan.interface_key(mk)) for mk, _, _ in loads]
                plan.force_slots[id(f)] = slots
                plan.touched.update(s for s in slots if s >= 0)
            entries.append((slots, loads))
        n = len(plan.keys)
        acc = np.zeros((n + 1, 6))
        lam = state.lam
        by_batch = {id(bt): (c1, c2) for bt, c1, c2 in coeffs}
        for bt, side, sel, slots, unique in plan.joint_sides:
            if sel.size:
                c = by_batch[id(bt)][side - 1]
                r = np.einsum("kei,ke->ki", c[sel], lam[bt.rows[sel]])          # minus the reactions (k, 6)
                if unique:
                    acc[slots] -= r
                else:
                    np.subtract.at(acc, slots, r)
        if entries:                      # all marker loads at once: a 0/1 scatter matrix of the entries' slots
            loads = [ld for _, lds in entries for ld in lds]
            key = (n,) + tuple(len(sl) for sl, _ in entries)
            scatter = plan.force_scatter.get(key)
            if scatter is None:
                scatter = np.zeros((n + 1, len(loads)))
                scatter[[sl for sls, _ in entries for sl in sls], np.arange(len(loads))] = 1.0
                scatter[n] = 0.0                 # slot −1: not an interface
                plan.force_scatter[key] = scatter
            rows = np.empty((len(loads), 6))
            rows[:, 0:3] = [F for _, F, _ in loads]
            rows[:, 3:6] = [M for _, _, M in loads]
            acc += scatter @ rows
        if n:
            A = state.rotations_flat()[plan.slot_bodies()]              # (n, 3, 3)
            acc[:n] = (acc[:n].reshape(n, 2, 3) @ A).reshape(n, 6)      # Aᵀ F, Aᵀ M
        return acc

    def _interface_key(self, mk):
        """(body name, interface) of a marker on an interface, or None (the ground, a plain marker)."""
        if mk.body is None:
            return None
        cache = self.__dict__.setdefault("_iface_keys", {})
        k = (id(mk.body), mk.name)
        if k not in cache:
            iface = mk.body.markers[mk.name].interface
            cache[k] = None if iface is None else (mk.body.name, iface)
        return cache[k]

    def _batch_interfaces(self, bt, side: int) -> list:
        """The interface keys of side 1 or 2 of a joint batch's joints (cached on the batch)."""
        attr = f"_ifaces{side}"
        keys = getattr(bt, attr, None)
        if keys is None:
            keys = [self._interface_key(getattr(j, f"marker{side}")) for j in bt.joints]
            setattr(bt, attr, keys)
        return keys

    def inertia_loads(self, body, state: State):
        """(a₀, α, ω) body frame of a body: a₀ = Aᵀ(v̇ − g), α = ω̇, ω."""
        bs = state.body(body)
        _, ws = self.body_slices(body)
        wd = state.wd[ws]
        acc = wd[0:3] if self.gravity is None else wd[0:3] - self.gravity
        return bs.A.T @ acc, wd[3:6].copy(), bs.omega.copy()

    def _geometric_stiffening(self, t, state, lam, coeffs, A_list, rw) -> dict:
        """Add K_geo(L) q to the modal rows of every body with the effect; {body name: K_geo}.

        L per body: its interface loads (one array over all slots), a₀ = Aᵀ(v̇ − g), α = ω̇ and the
        products ω_iω_j, gathered by index; K_geo = Σ_j L_j K̂_j is one product with the unit matrices.
        """
        plan = self._interface_plan()
        acc = self._interface_load_array(state, coeffs).reshape(-1)
        wd, w, x = state.wd, state.w, state.x
        A_flat = state.rotations_flat()
        out = {}
        for b in self.kgeo_bodies:
            gs = b.geometric_stiffening
            gather = gs.gather_plan(plan, b.name)
            xs, ws = self.body_slices(b)
            w0 = ws.start
            acc0 = wd[w0:w0 + 3] if self.gravity is None else wd[w0:w0 + 3] - self.gravity
            A = A_flat[plan.name_flat[b.name]]
            om = w[w0 + 3:w0 + 6]
            Kg = gs.matrix_from(acc, acc0 @ A, wd[w0 + 3:w0 + 6], om, gather)
            rw[w0 + 6: ws.stop] += Kg @ x[xs.start + 7: xs.stop]
            out[b.name] = Kg
        return out

    # ================================================================ energy, momentum
    def energy(self, state: State) -> dict:
        """{kinetic, elastic, gravity, forces, total} (J) at a state."""
        T = Ve = Vg = 0.0
        for g in self.groups:
            Mw, A = g.momenta(state.x, state.w)
            wb = g.w_blocks(state.w)
            T += 0.5 * float(np.sum(Mw * wb))
            xb = g.x_blocks(state.x)
            if g.m:
                q = xb[:, 7:]
                Ve += 0.5 * float(np.einsum("bi,bij,bj->", q, g.K, q))
                if g.second_order:    # W = ½K1qq + ⅓K2qqq + ¼K3qqqq (reduction/reduced_svk.py)
                    Ve += float(np.einsum("bijk,bi,bj,bk->", g.K2, q, q, q)) / 3.0
                    Ve += float(np.einsum("bijkl,bi,bj,bk,bl->", g.K3, q, q, q, q)) / 4.0
            if self.gravity is not None:
                S = g.first_moments(state.x)
                pos = g.mass[:, None] * xb[:, 0:3] + (A @ S[:, :, None])[:, :, 0]
                Vg -= float(np.sum(pos @ self.gravity))
        Vf = 0.0
        for f in self.forces:
            pe = getattr(f, "potential_energy", None)
            if pe is not None:
                Vf += float(pe(state.t, state))
        return {"kinetic": T, "elastic": Ve, "gravity": Vg, "forces": Vf, "total": T + Ve + Vg + Vf}

    def momentum(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """(linear momentum (3,) kg·m/s, angular momentum about the inertial origin (3,) kg·m²/s)."""
        P = np.zeros(3)
        L = np.zeros(3)
        for g in self.groups:
            Mw, A = g.momenta(state.x, state.w)
            r = g.x_blocks(state.x)[:, 0:3]
            P += Mw[:, 0:3].sum(axis=0)
            L += np.sum(np.cross(r, Mw[:, 0:3]) + (A @ Mw[:, 3:6, None])[:, :, 0], axis=0)
        return P, L

    # ================================================================ angles
    def track_angle(self, joint, phi: float) -> None:
        """Start tracking a revolute joint's angle with ``phi`` (rad) as the reference for unwrapping."""
        self.angle_memory[id(joint)] = float(phi)
        self._tracked_angles[id(joint)] = joint

    def update_angle_memory(self, state: State) -> None:
        """After an accepted step: the unwrapped angles of tracked revolute joints become the references."""
        for key, j in self._tracked_angles.items():
            self.angle_memory[key] = state.joint_angle(j)

    # ================================================================ consistent initial values
    def project(self, t: float, x: np.ndarray, w: np.ndarray, tol: float = 1e-12, max_iterations: int = 20):
        """Mass-weighted projection of x onto g(x, t) = 0 and of w onto G w + ∂g/∂t = 0; returns (x, w, gap).

        gap: the largest |g| before the projection (m or dimensionless for direction rows).
        """
        if self.n_c == 0:
            return x, w, 0.0
        x = x.copy()
        g, G = self.constraints(t, x)
        gap = float(np.abs(g).max())
        L = self.length_scale
        for it in range(max_iterations):
            if np.abs(g).max() <= tol * L:
                break
            dx = self._weighted_correction(x, G, -g)
            x = self.advance(x, dx)
            g, G = self.constraints(t, x)
        else:
            worst = self._worst_joint(g)
            raise ConvergenceError(f"initial configuration: the joints cannot be closed (max |g| = "
                                   f"{np.abs(g).max():.3g} after {max_iterations} projections, worst joint "
                                   f"'{worst}'): check the marker positions and joint axes")
        gt = self._constraint_rate(t, x)
        w = w + self._weighted_correction(x, G, -(G @ w + gt))
        return x, w, gap

    def _weighted_correction(self, x, G, rhs):
        """The δ of least M-norm with G δ = rhs (KKT system; M may be singular off the constraints' null space)."""
        nw, nc = self.n_w, G.shape[0]
        S = np.zeros((nw + nc, nw + nc))
        S[:nw, :nw] = self.mass_matrix(x)
        S[:nw, nw:] = G.T
        S[nw:, :nw] = G
        b = np.concatenate([np.zeros(nw), rhs])
        try:
            return np.linalg.solve(S, b)[:nw]
        except np.linalg.LinAlgError:
            return np.linalg.lstsq(S, b, rcond=None)[0][:nw]

    def _worst_joint(self, g) -> str:
        k = int(np.argmax(np.abs(g)))
        for j in self.active_joints:
            if k in self.joint_rows[id(j)]:
                return j.name
        return "?"

    def _constraint_rate(self, t: float, x: np.ndarray, kinematics=None) -> np.ndarray:
        """∂g/∂t by a central difference at fixed x (zero for scleronomic joints): the kinematics of x are
        computed once (or taken from ``kinematics``) for both sides."""
        eps = 1e-6 * max(1.0, abs(t))
        kin = self.kinematics(x) if kinematics is None else kinematics
        return (self.constraints(t + eps, x, False, kin)[0] - self.constraints(t - eps, x, False, kin)[0]) / (2 * eps)

    def constraint_acceleration_term(self, t: float, x: np.ndarray, w: np.ndarray) -> np.ndarray:
        """γ with d²g/dt² = G ẇ + γ: the second derivative of g along x ∘ exp(s w) at time t + s (central difference).

        Used for the consistent initial accelerations only (not in the steps).
        """
        if self.n_c == 0:
            return np.zeros(0)
        vmax = float(np.max(np.abs(w) / self._scales, initial=0.0))
        s = 1e-3 / max(vmax, 1.0)
        gp = self.constraints(t + s, self.advance(x, s * w), False)[0]
        gm = self.constraints(t - s, self.advance(x, -s * w), False)[0]
        g0 = self.constraints(t, x, False)[0]
        return (gp - 2.0 * g0 + gm) / (s * s)

    def consistent_accelerations(self, t: float, x: np.ndarray, w: np.ndarray):
        """(ẇ, λ) solving M ẇ + Gᵀλ = f − h, G ẇ = −γ at (t, x, w)."""
        nw, nc = self.n_w, self.n_c
        res = np.zeros(nw + nc)
        G = np.zeros((nc, nw))
        zero_wd = np.zeros(nw)
        state, M_list, kgeo = self.evaluate(t, x, w, zero_wd, np.zeros(nc), res, G)
        Mfull = self.mass_matrix(x)
        S = np.zeros((nw + nc, nw + nc))
        S[:nw, :nw] = Mfull
        S[:nw, nw:] = G.T
        S[nw:, :nw] = G
        rhs = np.concatenate([-res[:nw], -self.constraint_acceleration_term(t, x, w)])
        try:
            sol = np.linalg.solve(S, rhs)
        except np.linalg.LinAlgError:
            raise InputError("consistent initial accelerations: the constraint Jacobian is rank deficient "
                             "(redundant joints, e.g. two revolute joints on one hinge line, or a joint that "
                             "locks what another already locks); use spherical joints for the redundant ones") from None
        if not np.all(np.isfinite(sol)) or np.linalg.cond(S) > 1e14:
            raise InputError("consistent initial accelerations: the constraint Jacobian is rank deficient "
                             "(redundant joints); remove or relax the redundant constraints")
        return sol[:nw], sol[nw:]


def rotation_about(axis, angle: float) -> np.ndarray:
    """Rotation matrix of ``angle`` (rad) about ``axis``."""
    a = np.asarray(axis, dtype=float)
    return quaternion_to_matrix(quaternion_exp(a / np.linalg.norm(a) * angle))


