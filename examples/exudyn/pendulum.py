"""The recipe: an Exudyn body from the file `nomo reduce --exudyn` writes, hinged at an interface (docs/exudyn.md).

    nomo reduce examples/exudyn/soft_bar.toml -o bar.h5 --exudyn bar.npz
    nomo simulate examples/exudyn/soft_bar_pendulum.toml -o out/soft-bar
    python examples/exudyn/pendulum.py bar.npz [--dt 5e-4] [--t-end 0.5] [--nomo out/soft-bar/results.h5]
                                       [--uncorrected-gravity] [--ground-point X Y Z]

Only Exudyn's documented interface is used (exudyn.FEM.ObjectFFRFreducedOrderInterface,
MarkerSuperElementRigid, ObjectJointGeneric, a force user function), in three steps:

1. ``body``: LoadFromFile of the npz, AddObjectFFRFreducedOrder with gravity (Exudyn adds
   LoadMassProportional on MarkerBodyMass) and, unless the modes are Buckens modes, the gravity
   moment of the deformation as a force user function (``gravity_moment_of_deformation``): Exudyn's
   load takes the moment of the undeformed mass only, exact where Φ_tᵀMΨ = 0 (Buckens modes, for which
   the correction is 0).
2. ``interface_marker``: MarkerSuperElementRigid on the interface's nodes with the file's weights
   (interfaceNodes_<name>, interfaceWeights_<name>) and the offset that moves its point Σ w_k xRef_k to
   the interface's reference point interfacePoint_<name> (0 for the patch centroid, the default).
3. The other side of the joint at that point (body frame, so R0 p + r0 in global axes): a joint whose
   markers do not coincide at t = 0 is closed by Exudyn's first step as an impact.

``pendulum`` puts them together for a body hinged at one interface about a body-frame axis, released at
rest, and returns the hinge angle and the elastic deflection of another interface (its weighted patch
mean in the body frame), the quantities `nomo simulate` writes as angle.<joint> and <body>.<marker>.e*.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

AXES = "xyz"


def load_fields(npz: str) -> dict:
    """The npz of `nomo reduce --exudyn` as a dict of arrays (strings as str)."""
    with np.load(npz, allow_pickle=True) as z:
        return {k: (z[k].item() if z[k].dtype.kind in "UO" and z[k].ndim == 0 else z[k]) for k in z.files}


def gravity_moment_of_deformation(exu, cms, gravity):
    """Force user function: the generalised force G_localᵀ ((Φ_tᵀMΨ ζ) × Aᵀg) on the Euler parameters, 0 elsewhere.

    The gravity potential of the body is −g·(m r + A (S + Φ_tᵀMΨ ζ)), S the first moment of the undeformed
    body; Exudyn's LoadMassProportional on an ObjectFFRFreducedOrder keeps the S part of its moment only.
    """
    from exudyn.rigidBodyUtilities import EulerParameters2GLocal

    g = np.asarray(gravity, dtype=float)
    coupling = np.asarray(cms.mPhitTPsi, dtype=float)
    n = 7 + coupling.shape[1]

    def force(mbs, t, item, q, q_t):
        f = np.zeros(n)
        A = np.asarray(mbs.GetNodeOutput(cms.nRigidBody, exu.OutputVariableType.RotationMatrix)).reshape(3, 3)
        ep = np.asarray(q[3:7]) + np.asarray(cms.rotationParameters0)   # q: displacements from the reference
        f[3:7] = EulerParameters2GLocal(ep).T @ np.cross(coupling @ np.asarray(q[7:]), A.T @ g)
        return f

    return force


def body(exu, mbs, fields: dict, gravity=(0.0, 0.0, 0.0), position=(0.0, 0.0, 0.0),
         stiffness_damping: float = 0.0, correct_gravity: bool = True) -> tuple:
    """(cms, the dict AddObjectFFRFreducedOrder returns) for the exported fields at ``position``."""
    from exudyn.FEM import ObjectFFRFreducedOrderInterface

    cms = ObjectFFRFreducedOrderInterface()
    cms.SetWithDictionary(fields)
    uf = 0
    if correct_gravity and np.any(np.asarray(gravity, dtype=float) != 0.0):   # a no-op for Buckens modes
        uf = gravity_moment_of_deformation(exu, cms, gravity)
    # UFmassMatrix = 0: Exudyn's C++ floating-frame terms; UFforce is added to them
    d = cms.AddObjectFFRFreducedOrderWithUserFunctions(exu, mbs, positionRef=list(position), gravity=list(gravity),
                                                       UFforce=uf, UFmassMatrix=0,
                                                       stiffnessProportionalDamping=stiffness_damping)
    return cms, d


def interface_marker(mbs, fields: dict, obj: int, name: str) -> tuple[int, np.ndarray]:
    """(MarkerSuperElementRigid on interface ``name``, its reference point in the body frame)."""
    import exudyn.itemInterface as eii

    if f"interfaceNodes_{name}" not in fields:
        have = sorted(k[len("interfaceNodes_"):] for k in fields if k.startswith("interfaceNodes_"))
        raise SystemExit(f"no interface '{name}' in the file (interfaces: {', '.join(have)})")
    nodes = np.asarray(fields[f"interfaceNodes_{name}"], dtype=int)
    w = np.asarray(fields[f"interfaceWeights_{name}"], dtype=float)
    point = np.asarray(fields[f"interfacePoint_{name}"], dtype=float)
    x_avg = w @ np.asarray(fields["xRef"], dtype=float).reshape(-1, 3)[nodes]
    marker = mbs.AddMarker(eii.MarkerSuperElementRigid(bodyNumber=obj, meshNodeNumbers=[int(k) for k in nodes],
                                                       weightingFactors=[float(x) for x in w],
                                                       offset=list(point - x_avg)))
    return marker, point


def pendulum(npz: str, hinge: str, axis: str, tip: str, gravity, dt: float, t_end: float,
             output_dt: float = 0.01, rho_inf: float = 0.9, correct_gravity: bool = True,
             ground_point=None) -> dict:
    """Hinge interface ``hinge`` to the ground about body axis ``axis`` ("x", "y" or "z"), release at rest.

    ``ground_point`` (m, default: the interface point) is the ground marker's position, for showing what
    a gap does. Returns t (k,), angle (k,) rad (the hinge marker's rotation about the axis) and tip (k, 3) m (the
    weighted mean of Ψζ over interface ``tip``, body frame), every ``output_dt``.
    """
    import exudyn as exu
    import exudyn.itemInterface as eii

    fields = load_fields(npz)
    mbs = exu.SystemContainer().AddSystem()
    cms, d = body(exu, mbs, fields, gravity=gravity, correct_gravity=correct_gravity)
    marker, point = interface_marker(mbs, fields, d["oFFRFreducedOrder"], hinge)
    ground = mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=mbs.AddObject(eii.ObjectGround()),
                                               localPosition=list(point if ground_point is None
                                                                  else ground_point)))   # body: unrotated at 0
    free = [1, 1, 1, 1, 1, 1]
    free[3 + AXES.index(axis)] = 0
    mbs.AddObject(eii.ObjectJointGeneric(markerNumbers=[ground, marker], constrainedAxes=free))
    OV = exu.OutputVariableType
    s_rot = mbs.AddSensor(eii.SensorMarker(markerNumber=marker, outputVariableType=OV.Rotation, storeInternal=True))
    s_q = mbs.AddSensor(eii.SensorNode(nodeNumber=d["nGenericODE2"], outputVariableType=OV.Coordinates,
                                       storeInternal=True))
    mbs.Assemble()
    ss = exu.SimulationSettings()
    ti = ss.timeIntegration
    ti.endTime, ti.numberOfSteps, ti.verboseMode = t_end, int(round(t_end / dt)), 0
    ti.generalizedAlpha.spectralRadius = rho_inf
    ss.solution.file.write = False
    ss.solution.sensors.writePeriod = output_dt
    if not mbs.SolveDynamic(ss):
        raise RuntimeError("Exudyn's solver failed")
    rot, q = mbs.GetSensorStoredData(s_rot), mbs.GetSensorStoredData(s_q)[:, 1:]
    nodes = np.asarray(fields[f"interfaceNodes_{tip}"], dtype=int)
    w = np.asarray(fields[f"interfaceWeights_{tip}"], dtype=float)
    psi = np.asarray(fields["modeBasis"], dtype=float).reshape(-1, 3, q.shape[1])[nodes]
    return {"t": rot[:, 0], "angle": rot[:, 1 + AXES.index(axis)], "tip": q @ np.einsum("k,kam->am", w, psi).T}


def compare_with_nomo(result: dict, results_h5: str, joint: str = "hinge", marker: str = "bar.tip") -> dict:
    """Max differences to `nomo simulate`'s results.h5: angle (of its peak) and tip deflection (of its peak)."""
    import h5py

    with h5py.File(results_h5, "r") as h:
        t = h["t"][:]
        angle = np.radians(h[f"outputs/angle.{joint}"][:])
        tip = np.stack([h[f"outputs/{marker}.e{c}"][:] for c in "xyz"], axis=1)
    if t.shape != result["t"].shape or not np.allclose(t, result["t"], rtol=0, atol=1e-9):
        raise SystemExit(f"{results_h5}: other output times than this run's (give the scene's output.dt and t_end)")
    peak = float(np.linalg.norm(tip, axis=1).max())
    return {"angle": float(np.abs(result["angle"] - angle).max() / np.abs(angle).max()),
            "tip": float(np.linalg.norm(result["tip"] - tip, axis=1).max() / peak), "tip_peak_m": peak,
            "tip_peak_ratio": float(np.linalg.norm(result["tip"], axis=1).max() / peak)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("npz")
    ap.add_argument("--hinge", default="root")
    ap.add_argument("--axis", default="x", choices=list(AXES))
    ap.add_argument("--tip", default="tip")
    ap.add_argument("--gravity", type=float, nargs=3, default=[0.0, -9.81, 0.0])
    ap.add_argument("--dt", type=float, default=5e-4)
    ap.add_argument("--t-end", type=float, default=0.5)
    ap.add_argument("--uncorrected-gravity", action="store_true", help="leave out the deformation's gravity moment")
    ap.add_argument("--ground-point", type=float, nargs=3, metavar=("X", "Y", "Z"),
                    help="put the ground marker here instead of at the interface point (shows a joint gap)")
    ap.add_argument("--nomo", metavar="RESULTS.h5", help="compare with `nomo simulate`'s results of the same scene")
    a = ap.parse_args(argv)
    r = pendulum(a.npz, a.hinge, a.axis, a.tip, a.gravity, a.dt, a.t_end, correct_gravity=not a.uncorrected_gravity,
                 ground_point=a.ground_point)
    print("t [s], hinge angle [deg], tip deflection ex ey ez [m] (body frame)")
    for k in range(0, len(r["t"]), max(1, len(r["t"]) // 10)):
        print(f"{r['t'][k]:.3f}  {np.degrees(r['angle'][k]):9.4f}  " + "  ".join(f"{u: .4e}" for u in r["tip"][k]))
    if a.nomo:
        e = compare_with_nomo(r, a.nomo)
        print(f"vs nomo simulate ({a.nomo}): max angle difference {e['angle']:.2e} of the peak angle, max tip "
              f"difference {e['tip']:.2e} of the peak deflection {e['tip_peak_m']:.3e} m (Exudyn's peak "
              f"{e['tip_peak_ratio']:.2f}x nomo's)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
