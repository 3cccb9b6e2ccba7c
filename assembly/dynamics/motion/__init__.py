"""Assembly motion: parts flown into place by rigid-body spacetime constraints.

``body`` holds a part's mass properties, ``path`` one part's path as a spacetime
problem (pose samples on SE(3), Newton-Euler dynamics, clearance to the parts in place)
and its SQP, ``order`` the disassembly order and directions, ``plan`` the whole
assembly's motion, ``files`` ``motion.csv`` and ``motion.glb``.
"""
