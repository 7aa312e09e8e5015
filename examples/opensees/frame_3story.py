"""A 3-story shear frame in openseespy on 4 isolators (one per column line), for
``vfs cosim --opensees``: the building of ``examples/structure_3story_hybrid.json``.

2-D, four column lines 6 m apart, stories 3.5 m. Every level (the isolation slab, level 0, and
floors 1-3) has a mass of 125 t, lumped at its four nodes; floors 1-3 are rigid in their plane
(``equalDOF`` along x) and the columns (``elasticBeamColumn``) have their ends fixed against
rotation, so that each story is a shear spring of 2.0e8, 1.6e8 and 1.2e8 N/m (four columns,
12 E I / h^3 each). Damping: Rayleigh 2 % at the first two fixed-base modes, the mass term on the
floors, the stiffness term on the columns (``region``), as the stick model defines it.

The file builds the model and analyses nothing. It names the isolators: ``(ground_node,
structure_node, W)``, W the vertical load of each bearing [N] (a quarter of the weight).
"""

import numpy as np
import openseespy.opensees as ops

G = 9.80665
SPAN, H = 6.0, 3.5
MASS = 125_000.0  # kg per level
K_STORY = (2.0e8, 1.6e8, 1.2e8)  # N/m, stories 1-3
E = 2.0e11  # Pa
A = 0.05  # m^2 (axial: the vertical dofs are fixed anyway)

ops.wipe()
ops.model("basic", "-ndm", 2, "-ndf", 3)
lines = range(4)


def tag(level, line):
    return 100 * (level + 1) + line  # level -1 = the ground nodes under the bearings


for j in lines:
    ops.node(tag(-1, j), j * SPAN, 0.0)
    ops.fix(tag(-1, j), 1, 1, 1)
    for level in range(4):
        n = tag(level, j)
        ops.node(n, j * SPAN, level * H)
        ops.fix(n, 0, 1, 1)  # shear building: vertical and rotation fixed
        ops.mass(n, MASS / 4, 0.0, 0.0)
for level in range(1, 4):
    for j in lines[1:]:
        ops.equalDOF(tag(level, 0), tag(level, j), 1)

ops.geomTransf("Linear", 1)
columns = []
for story, k in enumerate(K_STORY, start=1):
    inertia = (k / 4) * H**3 / (12 * E)
    for j in lines:
        e = 1000 + 10 * story + j
        ops.element("elasticBeamColumn", e, tag(story - 1, j), tag(story, j), A, E, inertia, 1)
        columns.append(e)

# Rayleigh 2 % at the fixed-base modes 1 and 2 (levels 1-3)
k_below, k_above = np.array(K_STORY), np.array([*K_STORY[1:], 0.0])
K = np.diag(k_below + k_above) - np.diag(K_STORY[1:], 1) - np.diag(K_STORY[1:], -1)
w = np.sqrt(np.sort(np.linalg.eigvals(K / MASS).real))
zeta = 0.02
a0 = 2 * zeta * w[0] * w[1] / (w[0] + w[1])
a1 = 2 * zeta / (w[0] + w[1])
floors = [tag(level, j) for level in range(1, 4) for j in lines]
# "-eleOnly" and "-nodeOnly": a region of elements also holds their nodes, one of nodes the
# elements between them, and each would reset the other's factors
ops.region(1, "-eleOnly", *columns, "-rayleigh", 0.0, 0.0, a1, 0.0)
ops.region(2, "-nodeOnly", *floors, "-rayleigh", a0, 0.0, 0.0, 0.0)

W = 4 * MASS * G / 4  # each bearing carries a quarter of the four levels
isolators = [(tag(-1, j), tag(0, j), W) for j in lines]
