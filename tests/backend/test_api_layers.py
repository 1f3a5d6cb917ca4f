"""The routers only translate between HTTP and the domain: what several of them share lives in
``backend/api/`` (``field_http.py``, ``vehicle_http.py``), never in one router imported by another
(docs/ARCHITECTURE.md)."""

from __future__ import annotations

import ast
from pathlib import Path

import backend.api.routes as routes_package

ROUTES = Path(routes_package.__file__).parent


def imported_modules(path: Path) -> set[str]:
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # from . import x / from .x import y
                found.add(f"backend.api.routes.{base}".rstrip("."))
                found.update(f"backend.api.routes.{a.name}" for a in node.names if not base)
            else:
                found.add(base)
                found.update(f"{base}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
    return found


def test_no_router_imports_another_router():
    routers = sorted(p for p in ROUTES.glob("*.py") if p.name != "__init__.py")
    assert len(routers) > 5  # the package is where this test thinks it is
    crossings = {
        p.name: sorted(m for m in imported_modules(p) if m.startswith("backend.api.routes")) for p in routers
    }
    assert {name: mods for name, mods in crossings.items() if mods} == {}
