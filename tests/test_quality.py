"""Static checks run as part of the test suite: ruff, mypy, and the one-way package layering."""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("vision", "fuzzy", "codegen", "fuzzytrack")

#: Data flows frame -> vision -> fuzzy -> fuzzytrack and rules -> fuzzy -> codegen -> firmware;
#: a package may import only what lies upstream of it.
ALLOWED: dict[str, set[str]] = {
    "vision": set(),
    "fuzzy": set(),
    "codegen": {"fuzzy"},
    "fuzzytrack": {"vision", "fuzzy", "codegen"},
}


def _tool(name: str) -> list[str]:
    if shutil.which(name, path=str(Path(sys.executable).parent)):
        return [str(Path(sys.executable).parent / name)]
    return [sys.executable, "-m", name]


def test_ruff_clean() -> None:
    r = subprocess.run([*_tool("ruff"), "check", "."], cwd=REPO, capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.mark.slow
def test_mypy_clean() -> None:
    r = subprocess.run([*_tool("mypy")], cwd=REPO, capture_output=True, text=True, check=False, timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.mark.parametrize("package", PACKAGES)
def test_layering(package: str) -> None:
    bad: list[str] = []
    for path in sorted((REPO / package).rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            for name in names:
                top = name.split(".")[0]
                if top in PACKAGES and top != package and top not in ALLOWED[package]:
                    bad.append(f"{path.relative_to(REPO)}:{node.lineno} imports {name}")
    assert not bad, "imports against the data flow:\n" + "\n".join(bad)


#: The rooms of the application, bottom first: a room may import its own modules and
#: those of lower ranks, never one of the same or a higher rank (``runlog`` and ``pic``
#: share the bottom and stay independent; ``__main__`` is the entry point above the CLI).
ROOM_RANKS: dict[str, int] = {
    "fuzzytrack.runlog": 0,
    "fuzzytrack.pic": 0,
    "fuzzytrack.robot": 1,
    "fuzzytrack.sim": 2,
    "fuzzytrack.analysis": 3,
    "fuzzytrack.cli": 4,
    "fuzzytrack.__main__": 5,
}


def _room(module: str) -> str:
    """``fuzzytrack.robot.link`` -> ``fuzzytrack.robot``; ``fuzzytrack`` itself stays."""
    return ".".join(module.split(".")[:2])


def _fuzzytrack_imports(path: Path) -> list[tuple[int, str]]:
    """(line, imported fuzzytrack module) for every absolute import in ``path``, late ones too."""
    out: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.startswith("fuzzytrack.")]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module == "fuzzytrack":  # ``from fuzzytrack import runlog``
                out += [(node.lineno, f"fuzzytrack.{a.name}") for a in node.names]
            elif node.module.startswith("fuzzytrack."):
                out.append((node.lineno, node.module))
    return out


def test_fuzzytrack_rooms_in_order() -> None:
    """No room of ``fuzzytrack`` imports a room of the same or a higher rank; every file is in a room."""
    bad: list[str] = []
    for path in sorted((REPO / "fuzzytrack").rglob("*.py")):
        module = ".".join(path.relative_to(REPO).with_suffix("").parts).removesuffix(".__init__")
        if module == "fuzzytrack":
            assert not _fuzzytrack_imports(path), "fuzzytrack/__init__.py imports a room"
            continue
        room = _room(module)
        if room not in ROOM_RANKS:
            bad.append(f"{path.relative_to(REPO)}: room {room} has no place in ROOM_RANKS")
            continue
        for line, name in _fuzzytrack_imports(path):
            target = _room(name)
            if target != room and ROOM_RANKS.get(target, 99) >= ROOM_RANKS[room]:
                bad.append(f"{path.relative_to(REPO)}:{line} ({room}) imports {name} ({target})")
    assert not bad, "imports against the room order:\n" + "\n".join(bad)


def _module_imports(package: str) -> dict[str, set[str]]:
    """Each module of ``package`` -> the modules of ``package`` it imports, wherever in it.

    Late imports inside functions count (they are the same dependency, only deferred);
    ``import a.b`` counts as an edge to ``a.b`` alone, not to the package ``a`` it passes through.
    """
    root = REPO / package
    modules = {
        ".".join(p.relative_to(REPO).with_suffix("").parts).removesuffix(".__init__"): p
        for p in sorted(root.rglob("*.py"))
    }
    graph: dict[str, set[str]] = {}
    for mod, path in modules.items():
        edges: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                # ``from pkg import mod`` imports the module pkg.mod; ``from pkg import name``, pkg.
                subs = [f"{node.module}.{a.name}" for a in node.names]
                targets = [s for s in subs if s in modules]
                if len(targets) < len(subs):
                    targets.append(node.module)
            edges.update(t for t in targets if t in modules and t != mod)
        graph[mod] = edges
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` (a path that starts and ends at the same module), or None."""
    state: dict[str, int] = {}  # 1 on the current path, 2 finished
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return [*path[path.index(nxt) :], nxt]
            if nxt not in state and (found := visit(nxt)) is not None:
                return found
        path.pop()
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state and (found := visit(start)) is not None:
            return found
    return None


def test_cycle_check_sees_a_late_import() -> None:
    # The check itself: a method's late import back into its caller is a cycle.
    assert _cycle({"fuzzy.system": {"fuzzy.io"}, "fuzzy.io": {"fuzzy.system"}}) == [
        "fuzzy.io",
        "fuzzy.system",
        "fuzzy.io",
    ]
    assert _cycle({"fuzzy.io": {"fuzzy.system"}, "fuzzy.system": set()}) is None


@pytest.mark.parametrize("package", ["fuzzy", "codegen"])
def test_no_import_cycles(package: str) -> None:
    graph = _module_imports(package)
    assert graph["fuzzy.io" if package == "fuzzy" else "codegen.emit_c"], "the graph sees imports"
    cycle = _cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])
