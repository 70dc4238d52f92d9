"""The small bar that several test files build from TOML: mesh, material and two interfaces.

A 0.4 x 0.08 x 0.05 m steel bar (long axis z), hexahedra of 25 mm (16 x 4 x 2 cells, mirror-symmetric
in x and y), Q2 displacements by default: 4455 DOFs. Interfaces root (end0, z = 0) and tip (end1,
z = 0.4), reference points at the patch centroids. Prepend a title and append supports, loads,
[modes] or [analysis] to make a case or a body file of it.
"""

BAR_MESH = """
[mesh]
builder = "bar"
params = { length = 0.4, width = 0.08, height = 0.05 }
size = 0.025
hex = true
order = 1
[materials]
steel = "E=210e9,nu=0.3,rho=7850"
[interfaces.root]
surface = "end0"
[interfaces.tip]
surface = "end1"
"""
# The bar's dimensions and element size, for the closed-form condition number of its stiffness.
BAR = {"length": 0.4, "width": 0.08, "height": 0.05, "size": 0.025}
