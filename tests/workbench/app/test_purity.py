"""The workbench's model and drawing modules are pure: no viser (only scene, gui, server do)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

APP = Path(__file__).resolve().parents[3] / "workbench" / "app"
PURE = ("state.py", "live.py", "posing.py", "overlays.py", "render.py", "frames.py", "engine.py",
        "track_files.py", "worker.py")


def imported_roots(path: Path) -> set[str]:
    roots = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            roots.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            roots.add(node.module.split(".")[0])
    return roots


@pytest.mark.parametrize("name", PURE)
def test_pure_module_imports_no_viser_or_rerun(name):
    roots = imported_roots(APP / name)
    assert not roots & {"viser", "rerun", "playwright"}, f"{name} imports {sorted(roots)}"


def test_only_the_edge_modules_import_viser():
    users = sorted(p.name for p in APP.glob("*.py") if "viser" in imported_roots(p))
    assert users == ["gui.py", "scene.py", "server.py"]
