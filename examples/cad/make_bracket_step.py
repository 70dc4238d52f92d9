"""Write bracket.step, the example CAD part of docs/cad.md (gmsh's OpenCASCADE kernel, millimetres).

    python examples/cad/make_bracket_step.py [-o examples/cad/bracket.step]

An aluminium angle bracket as a CAD tool would export it: a base plate 80 × 40 × 6 mm with a bolt hole
(Ø 10 mm) and an upright web 6 × 40 × 60 mm at its end, with a Ø 8 mm hole for a pin near its top. The
STEP file declares millimetres, so `nomo info` and `nomo mesh import` (units "file") read it in metres.
"""
import argparse
import os

import gmsh

ap = argparse.ArgumentParser()
ap.add_argument("-o", "--output", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "bracket.step"))
out = ap.parse_args().output
gmsh.initialize([], False)
gmsh.option.setNumber("General.Terminal", 0)
gmsh.option.setString("Geometry.OCCTargetUnit", "MM")   # the numbers below are mm (the unit is process-global)
occ = gmsh.model.occ
base = occ.addBox(0, 0, 0, 80, 40, 6)
web = occ.addBox(74, 0, 0, 6, 40, 66)
bolt = occ.addCylinder(20, 20, -1, 0, 0, 8, 5)
pin = occ.addCylinder(73, 20, 56, 8, 0, 0, 4)
part, _ = occ.fuse([(3, base)], [(3, web)])
part, _ = occ.cut(part, [(3, bolt), (3, pin)])
occ.synchronize()
gmsh.write(out)
gmsh.finalize()
print(out)
