"""Mesh skinning (libigl, trimesh): bind a mesh to a skeleton and deform it.

Layers: viewer -> skinning -> toolkit.
"""
