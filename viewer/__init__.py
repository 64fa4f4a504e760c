"""Open3D viewer: interactive window, offscreen renders; layers: viewer -> skinning -> toolkit."""
