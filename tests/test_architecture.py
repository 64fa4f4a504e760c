"""The house rules, read from the code: layers import one way, the core needs numpy + scipy.

``toolkit`` (the core) names no module of ``skinning``, ``viewer`` or
``evaluation``, not even inside a function; ``skinning`` and ``evaluation``
import ``toolkit`` only; ``viewer`` imports ``toolkit`` and ``skinning``; the
API (``motionlap/``) may call them all and none calls it. Every layer is
imported as ``motionlap.<layer>``. No two modules import each other, directly
or around a loop. The command line is assembled from the layers' entry points.
"""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import require_extra

from motionlap.toolkit.paths import REPO_ROOT

LAYERS = {"toolkit": set(), "skinning": {"toolkit"}, "evaluation": {"toolkit"},
          "viewer": {"toolkit", "skinning"}, "batch": {"toolkit", "skinning", "viewer"}}
# motionlap/ (the public API) sits on top: it may call every layer, no layer calls it
API = "motionlap"
LAYERS[API] = set(LAYERS) - {API}
# what the core may import beyond the standard library: numpy, scipy, optional speed-ups
CORE_THIRD_PARTY = {"numpy", "scipy", "threadpoolctl"}
COMMANDS = ("info", "edit", "bench", "demo", "view", "render", "compare", "evaluate", "skin",
            "retarget", "batch")


def module_name(path: Path) -> str:
    """The installed name of a file of the checkout: ``toolkit/io.py`` is
    ``motionlap.toolkit.io``."""
    rel = path.relative_to(REPO_ROOT).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts if parts[0] == "motionlap" else ("motionlap", *parts))


def layer_of(name: str) -> str | None:
    """``toolkit`` of ``motionlap.toolkit.io``; None for a module outside the layers."""
    parts = name.split(".")
    if parts[0] != "motionlap":
        return None
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else API


def imports_of(path: Path, module: str | None = None) -> set[str]:
    """Every module an ``import`` or ``from ... import`` anywhere in the file names, absolute.

    ``module`` is the file's dotted name (default: from its place in the repository).
    """
    tree = ast.parse(path.read_text(encoding="utf-8"))
    module = module or module_name(path)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
                if node.module is None:  # from . import x: x may be a module
                    found.update(f"{mod}.{a.name}" for a in node.names)
                found.add(mod)
            else:
                found.add(node.module)
    return found


def project_modules() -> dict[str, set[str]]:
    graph = {}
    for layer in LAYERS:
        for path in sorted((REPO_ROOT / layer).rglob("*.py")):
            graph[module_name(path)] = imports_of(path)
    return graph


def test_layers_import_one_way():
    bad = []
    for mod, imported in project_modules().items():
        layer = layer_of(mod)
        for name in imported:
            top = layer_of(name)
            if top is not None and top != layer and top not in LAYERS[layer]:
                bad.append(f"{mod} imports {name}")
    assert not bad, bad


def test_the_layers_are_imported_by_their_one_name():
    """``motionlap.toolkit``, never ``toolkit``: run from the checkout, the bare name is
    the same files loaded a second time (two copies of every class)."""
    files = [p for p in REPO_ROOT.rglob("*.py")
             if not {".venv", ".git", "build"} & set(p.relative_to(REPO_ROOT).parts)]
    bad = [f"{p.relative_to(REPO_ROOT)} imports {name}" for p in files
           for name in imports_of(p, "motionlap.x") if name.split(".")[0] in set(LAYERS) - {API}]
    assert not bad, bad


def test_only_the_command_line_imports_a_cli_module():
    """A layer's ``cli.py`` holds its commands; what they call lives in the library, which
    the layers and the scripts call directly."""
    modules = dict(project_modules())
    modules.update({f"scripts.{p.stem}": imports_of(p, f"scripts.{p.stem}")
                    for p in sorted((REPO_ROOT / "scripts").glob("*.py"))})
    bad = [f"{mod} imports {name}" for mod, imported in modules.items()
           if not mod.endswith(".cli") for name in imported
           if layer_of(name) and name.rsplit(".", 1)[-1] == "cli"]
    assert not bad, bad


def test_core_needs_only_numpy_and_scipy():
    stdlib = set(sys.stdlib_module_names)
    bad = [f"{mod} imports {name}" for mod, imported in project_modules().items()
           if layer_of(mod) == "toolkit" for name in imported
           if name.split(".")[0] not in stdlib | CORE_THIRD_PARTY
           and layer_of(name) != "toolkit" and name != "motionlap"]
    assert not bad, bad


def test_no_import_cycles():
    graph = project_modules()
    edges = {m: {n for n in imported if n in graph and n != m} for m, imported in graph.items()}
    # a package's __init__ is imported by its modules: not an edge of its own
    state: dict[str, int] = {}
    cycle: list[str] = []

    def visit(m, stack):
        state[m] = 1
        for n in edges[m]:
            if state.get(n) == 1:
                cycle.extend(stack[stack.index(n):] + [n] if n in stack else [m, n])
                return True
            if n not in state and visit(n, stack + [n]):
                return True
        state[m] = 2
        return False

    for m in graph:
        if m not in state and visit(m, [m]):
            break
    assert not cycle, " -> ".join(cycle)


def test_the_reader_sees_imports_inside_functions_and_relative_ones(tmp_path):
    src = tmp_path / "mod.py"
    src.write_text("import numpy\n"
                   "from .graph import laplacian\n"
                   "from . import io\n"
                   "def f():\n"
                   "    from motionlap.viewer.app import EditorWindow\n"
                   "    import motionlap.skinning.bind as b\n")
    found = imports_of(src, "motionlap.toolkit.mod")
    assert {"numpy", "motionlap.toolkit.graph", "motionlap.toolkit.io", "motionlap.viewer.app",
            "motionlap.skinning.bind"} <= found


def test_flake8_is_clean():
    """One style for the whole tree (settings in .flake8): unused imports, names, lines."""
    require_extra("flake8", "test")
    r = subprocess.run([sys.executable, "-m", "flake8"], capture_output=True, text=True,
                       cwd=REPO_ROOT)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-1000:]


@pytest.mark.parametrize("command", COMMANDS)
def test_help_lists_every_layers_command(command):
    r = subprocess.run([sys.executable, "-m", "motionlap.toolkit.cli", "--help"],
                       capture_output=True, text=True, cwd=REPO_ROOT)
    assert r.returncode == 0, r.stderr
    listed = {line.split()[0] for line in r.stdout.splitlines()
              if line.startswith("    ") and line.split()}
    assert command in listed, r.stdout
