"""Run the Khronos glTF validator (npm package ``gltf-validator``) on a file.

The package is installed on first use into ``<cache>/node`` (default
``~/.cache/motionlap/node``, or ``$MOTIONLAP_NODE_CACHE``) with the ordinary
npm client; node runs it. ``python -m motionlap.skinning.validator --install`` does
only the installation (for CI set-up); ``python -m motionlap.skinning.validator X.glb``
prints the report summary and exits 1 on errors.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

from motionlap.toolkit.paths import cache_dir

PACKAGE = "gltf-validator"

_SCRIPT = r"""
const fs = require('fs');
const validator = require('gltf-validator');
const data = new Uint8Array(fs.readFileSync(process.argv[1]));
validator.validateBytes(data, {maxIssues: 200}).then(
  (report) => { process.stdout.write(JSON.stringify(report)); },
  (error) => { process.stderr.write(String(error)); process.exit(3); });
"""


def node_cache_dir() -> str:
    """``$MOTIONLAP_NODE_CACHE``, else ``<cache>/node``
    (:func:`motionlap.toolkit.paths.cache_dir`)."""
    return os.environ.get("MOTIONLAP_NODE_CACHE") or os.fspath(cache_dir("node"))


def tools_available() -> str | None:
    """None when node and npm are on PATH, else the reason they are not usable."""
    for tool in ("node", "npm"):
        if shutil.which(tool) is None:
            return f"{tool} not found on PATH (Debian: apt-get install nodejs npm)"
    return None


def install(cache: str | None = None) -> str:
    """Install ``gltf-validator`` into the cache folder (once); return that folder."""
    cache = cache or node_cache_dir()
    if os.path.isdir(os.path.join(cache, "node_modules", PACKAGE)):
        return cache
    os.makedirs(cache, exist_ok=True)
    subprocess.run(["npm", "install", "--no-audit", "--no-fund", "--prefix", cache, PACKAGE],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=600)
    return cache


def validate(path: str | os.PathLike, cache: str | None = None) -> dict:
    """Validator report of a .glb/.gltf (the validator's own JSON, as a dict)."""
    cache = install(cache)
    env = dict(os.environ, NODE_PATH=os.path.join(cache, "node_modules"))
    proc = subprocess.run(["node", "-e", _SCRIPT, os.fspath(path)], env=env,
                          capture_output=True, text=True, timeout=300)
    if proc.returncode != 0:
        raise RuntimeError(f"gltf-validator failed: {proc.stderr.strip()}")
    return json.loads(proc.stdout)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv == ["--install"]:
        print(install())
        return 0
    status = 0
    for path in argv:
        issues = validate(path)["issues"]
        print(f"{path}: {issues['numErrors']} errors, {issues['numWarnings']} warnings, "
              f"{issues['numInfos']} infos, {issues['numHints']} hints")
        shown: dict[str, int] = {}
        for m in issues.get("messages", []):
            shown[m["code"]] = shown.get(m["code"], 0) + 1
            if shown[m["code"]] <= 3:
                print(f"  [{m['severity']}] {m['code']}: {m['message']} "
                      f"({m.get('pointer', '')})")
        status |= int(issues["numErrors"] > 0)
    return status


if __name__ == "__main__":
    sys.exit(main())
