"""The numerical core must not pull in the edge (viser, rerun, the command line)."""

from __future__ import annotations

import pkgutil
import subprocess
import sys

import tracker_core


def test_core_imports_no_viser_or_rerun():
    modules = [m.name for m in pkgutil.walk_packages(tracker_core.__path__, "tracker_core.")]
    assert len(modules) > 5, modules
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        "bad = sorted(k for k in sys.modules if k.split('.')[0] in ('viser', 'rerun', 'workbench'))\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"tracker_core loaded edge modules: {out.stdout}"
