"""The layers run one way, read from the sources (every import, lazy ones too):
`recorderd -> processing.core`, `processing.* -> processing.core`, core -> nothing of ours."""
from __future__ import annotations

import ast

from recorderd_helpers import REPO

def _imports(path):
    """(module imported, line) for every import in the file, relative ones resolved."""
    pkg = path.relative_to(REPO).with_suffix("").parts[:-1]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            base = ".".join(pkg[: len(pkg) - node.level + 1]) if node.level else ""
            mod = ".".join(p for p in (base, node.module or "") if p)
            for a in node.names:  # `from processing import calibfile` imports processing.calibfile
                yield (f"{mod}.{a.name}" if node.module in (None, "processing") else mod), node.lineno


def _ours(mod):
    return mod.split(".")[0] in ("processing", "recorderd")


def test_recorderd_imports_nothing_of_processing_above_core():
    bad = [(str(p.relative_to(REPO)), m, n) for p in sorted((REPO / "recorderd").glob("*.py"))
           for m, n in _imports(p) if m.startswith("processing") and not m.startswith("processing.core")]
    assert not bad


def test_core_imports_nothing_of_ours_outside_core():
    bad = [(p.name, m) for p in sorted((REPO / "processing" / "core").glob("*.py"))
           for m, _ in _imports(p) if _ours(m) and not m.startswith("processing.core")]
    assert not bad


def test_the_desktop_does_not_import_the_daemon():
    bad = [(str(p.relative_to(REPO)), m) for p in sorted((REPO / "processing").rglob("*.py"))
           for m, _ in _imports(p) if m.split(".")[0] == "recorderd"]
    assert not bad
