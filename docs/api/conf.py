"""Sphinx settings of the API reference (``make docs``: docs/api -> out/docs; warnings are
errors)."""
project = "motionlap"
author = "the motionlap developers"
extensions = ["sphinx.ext.autodoc", "sphinx.ext.autosummary", "numpydoc"]
autosummary_generate = True
autodoc_default_options = {"members": True, "member-order": "bysource"}
autodoc_typehints = "none"          # the numpydoc sections state types and shapes
# optional extras (Open3D, libigl, Dask...) are imported where used: a module that names one
# at its top is documented without it
autodoc_mock_imports = ["open3d", "igl", "trimesh", "manifold3d", "meshopt", "DracoPy",
                        "distributed", "dask", "tqdm", "matplotlib", "PIL", "imageio_ffmpeg"]
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
html_theme = "alabaster"
exclude_patterns = ["_build"]
