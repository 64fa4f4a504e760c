"""motionlap core (numpy + scipy only): motion model, BVH IO, the 3D+t Laplacian and its solver; layers: viewer -> skinning -> toolkit."""
