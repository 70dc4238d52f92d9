"""Light floating-frame multibody integrator (reads modal data files; never imports DOLFINx, PETSc or ufl).

    from multibody import (System, GeneralizedAlpha, flexible_body, rigid_body, RevoluteJoint, ...)

    panel = flexible_body("panel.h5", "p1", modes=10, damping=True)
    sys = System([panel], gravity=(0, 0, -9.81))
    sys.add_joint(RevoluteJoint("h0", sys.ground.marker("o"), panel.marker("hinge"), axis=(0, 1, 0)))
    result = GeneralizedAlpha(sys, dt=1e-3, rho_inf=0.9).run(20.0)

The equations and the code names: docs/multibody.md.
"""
from multibody.bodies import Body, Ground, Marker, MarkerDef, flexible_body, rigid_body
from multibody.cables import CableLoop
from multibody.events import Event
from multibody.forces import ConstantTorque, ForceElement, MarkerLoad, RotationalSpringDamper, SpringDamper
from multibody.geometric_stiffness import GeometricStiffening
from multibody.inertia import BodyInertia
from multibody.integrator import GeneralizedAlpha, generalized_alpha_parameters
from multibody.joints import (
                              FixedJoint,
                              InlineJoint,
                              Joint,
                              PinnedRevoluteJoint,
                              PointJoint,
                              PrismaticJoint,
                              RevoluteJoint,
                              SphericalJoint,
)
from multibody.latches import Latch
from multibody.monitor import ValidityMonitor, ValidityWarning
from multibody.motors import JointMotor
from multibody.pulley_loops import PulleyLoop
from multibody.result import Counters, SimulationResult
from multibody.state import State
from multibody.statics import StaticResponse, modal_static
from multibody.system import System, rotation_about

__all__ = [
    "Body", "BodyInertia", "CableLoop", "ConstantTorque", "Counters", "Event", "FixedJoint", "ForceElement", "GeneralizedAlpha",
    "GeometricStiffening", "Ground", "InlineJoint", "Joint", "JointMotor", "Latch", "Marker", "MarkerDef", "MarkerLoad", "PinnedRevoluteJoint", "PointJoint", "PrismaticJoint", "PulleyLoop",
    "RevoluteJoint", "RotationalSpringDamper", "SimulationResult", "SphericalJoint", "SpringDamper", "State", "StaticResponse",
    "System", "ValidityMonitor", "ValidityWarning", "flexible_body", "generalized_alpha_parameters", "modal_static", "rigid_body",
    "rotation_about",
]
