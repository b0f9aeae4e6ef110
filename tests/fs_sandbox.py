"""Run one command on real, small file systems (tmpfs) mounted in a private mount namespace.

Used by tests/test_outputs_fs.py as ``unshare [--user --map-root-user] --mount python fs_sandbox.py SPEC``.
SPEC (JSON): ``mounts``: a list of ``{"dir", "size", "files": {name: text}, "ro"}`` (a tmpfs of that size
on ``dir``, the files written, then remounted read-only when ``ro``); ``cmd``: the command to run once
they are mounted. Prints one JSON object: ``rc``, ``stdout``, ``stderr`` and ``files`` (for every mount,
its file names -> their text). Every mount is unmounted in ``finally``; the namespace itself ends with
this process, so nothing can outlive it.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path


def _listing(d: Path) -> dict[str, str]:
    return {p.name: p.read_text(errors="replace") for p in sorted(d.iterdir())}


def main(spec: dict) -> dict:
    """Mount, run, list, unmount (see the module docstring)."""
    mounted: list[str] = []
    try:
        for m in spec["mounts"]:
            d = Path(m["dir"])
            d.mkdir(parents=True, exist_ok=True)
            subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={m['size']},mode=0755", "tmpfs", str(d)],
                           check=True, capture_output=True)
            mounted.append(str(d))
            for name, text in m.get("files", {}).items():
                (d / name).write_text(text)
            if m.get("ro"):
                subprocess.run(["mount", "-o", "remount,ro", str(d)], check=True, capture_output=True)
        r = subprocess.run(spec["cmd"], capture_output=True, text=True, timeout=120)
        return {"rc": r.returncode, "stdout": r.stdout, "stderr": r.stderr,
                "files": {m["dir"]: _listing(Path(m["dir"])) for m in spec["mounts"]}}
    finally:
        for d in reversed(mounted):
            subprocess.run(["umount", d], capture_output=True)


if __name__ == "__main__":
    print(json.dumps(main(json.loads(sys.argv[1]))))
