"""What a module's source imports, read with ast (for the package checks in test/)."""

from __future__ import annotations

import ast


def imported_modules(source: str) -> set[str]:
    """The top-level names of every absolute import of a module, wherever it stands
    (top-level, nested or lazy imports alike)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found |= {alias.name.split('.')[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.split('.')[0])
    return found
