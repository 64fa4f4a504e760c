"""motionlap's core (numpy + scipy only): the motion model, file IO, the 3D+t Laplacian, its solver.

The layers above it (skinning, evaluation, viewer) import it; it imports none of
them. docs/DESIGN.md is the map.
"""
