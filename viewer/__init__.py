"""Open3D viewer: interactive window and offscreen renders; layers: viewer -> skinning -> toolkit."""
