"""Layering: imports point one way, physics ← lab ← view ← serve ← tools ← cli.

Two tests of the same rule, from two sides:

* the **import graph**, read from every module's source (``ast``, imports inside functions
  included), with no hand-kept list: each module of ``wmr_lab/<layer>/`` may import only its own
  layer and the layers below; lessons import only the physics layer, the lesson contract and the
  view helpers; the pure layers never import viser, fastapi, uvicorn or starlette, and the view
  layer imports viser only inside functions;
* a **fresh interpreter** imports every pure module and every lesson and asserts that neither
  viser nor fastapi got loaded (an import hidden behind a helper would show up here).
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PACKAGE = REPO / "wmr_lab"
LAYERS = ("physics", "lab", "view", "serve", "tools", "cli")
RANK = {name: i for i, name in enumerate(LAYERS)}
WEB_STACK = ("viser", "fastapi", "uvicorn", "starlette")
LESSON_MAY_IMPORT = ("wmr_lab.physics", "wmr_lab.lab.lesson", "wmr_lab.view")


def module_name(path: Path) -> str:
    rel = path.relative_to(REPO).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def all_modules() -> dict[str, Path]:
    files = sorted(PACKAGE.rglob("*.py")) + sorted((REPO / "lessons").rglob("*.py"))
    return {module_name(p): p for p in files if "__pycache__" not in p.parts}


MODULES = all_modules()


def resolve(name: str) -> str:
    """``wmr_lab.view`` for ``from wmr_lab import view``; a name that is no module: its package."""
    while name and name not in MODULES and "." in name:
        name = name.rsplit(".", 1)[0]
    return name


def imports_of(path: Path, source: str | None = None) -> list[tuple[str, int, bool]]:
    """(imported module, line, at module level) for every import statement in the file."""
    tree = ast.parse(source if source is not None else path.read_text(encoding="utf-8"))
    top_level = {id(node) for node in tree.body}
    here = module_name(path)
    package = here if path.name == "__init__.py" else here.rpartition(".")[0]
    found: list[tuple[str, int, bool]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(a.name, node.lineno, id(node) in top_level) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            for a in node.names:
                target = f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base
                found.append((target, node.lineno, id(node) in top_level))
    return found


def layer_of(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "wmr_lab" or len(parts) < 2:
        return None
    if parts[1] == "cli":
        return "cli"
    return parts[1] if parts[1] in RANK else None


def violations(sources: dict[str, str] | None = None) -> list[str]:
    """Every import that breaks the rule; ``sources`` replaces some modules' text (for tests)."""
    sources = sources or {}
    bad: list[str] = []
    for name, path in MODULES.items():
        mine = layer_of(name)
        is_lesson = name.startswith("lessons")
        for target, line, top in imports_of(path, sources.get(name)):
            where = f"{path.relative_to(REPO)}:{line} imports {target}"
            root = target.split(".")[0]
            if root in WEB_STACK:
                if is_lesson or mine in ("physics", "lab"):
                    bad.append(f"{where} (the pure layers never import the web stack)")
                elif mine == "view" and (top or root != "viser"):
                    bad.append(f"{where} (the view layer imports viser only inside functions)")
                continue
            if root != "wmr_lab":
                continue
            target = resolve(target)
            if target == "wmr_lab":  # the package itself: always imported with any submodule
                continue
            if is_lesson:
                if not any(target == ok or target.startswith(ok + ".") for ok in LESSON_MAY_IMPORT):
                    bad.append(f"{where} (a lesson imports physics, the contract and view only)")
                continue
            theirs = layer_of(target)
            if mine is None or theirs is None:
                continue  # the package's own plumbing (__init__, _aliases)
            if RANK[theirs] > RANK[mine]:
                bad.append(f"{where} ({mine} may not import the {theirs} layer above it)")
    return bad


def test_every_module_is_in_a_layer() -> None:
    """A new module lands in a layer folder (or is the package's plumbing or cli.py)."""
    plumbing = {"wmr_lab", "wmr_lab._aliases"}
    stray = [
        n for n in MODULES if n.startswith("wmr_lab") and n not in plumbing and layer_of(n) is None
    ]
    assert not stray, f"modules outside the layer folders: {stray}"
    for layer in LAYERS[:-1]:
        assert any(layer_of(n) == layer for n in MODULES), f"no modules in wmr_lab/{layer}/"


def test_imports_point_one_way() -> None:
    bad = violations()
    assert not bad, "layering violations:\n" + "\n".join(bad)


@pytest.mark.parametrize(
    ("module", "source", "expected"),
    [
        ("wmr_lab.physics.kinematics", "from wmr_lab.lab import runner\n", "lab"),
        ("wmr_lab.physics.slip", "def f():\n    from wmr_lab.serve import live\n", "serve"),
        ("wmr_lab.physics.omni", "import viser\n", "web stack"),
        ("wmr_lab.lab.runner", "from wmr_lab import view\n", "view"),
        ("wmr_lab.view.scene", "import viser\n", "only inside functions"),
        ("lessons.icr", "from wmr_lab.lab.runner import run_lesson\n", "a lesson imports"),
        ("lessons.trailer", "def f():\n    from wmr_lab.tools import bench\n", "a lesson imports"),
    ],
)
def test_the_graph_check_catches(module: str, source: str, expected: str) -> None:
    """Positive controls: each forbidden import, added to a real module's text, is reported."""
    path = MODULES[module]
    text = path.read_text(encoding="utf-8") + "\n" + source
    assert not any(str(path.relative_to(REPO)) in b for b in violations())
    bad = violations({module: text})
    assert any(expected in b and str(path.relative_to(REPO)) in b for b in bad), bad


# --------------------------------------------------------------------------- fresh interpreter
PURE = sorted(
    n
    for n in MODULES
    if layer_of(n) in ("physics", "lab", "view") or n.startswith("lessons") or n == "wmr_lab"
)

PROBE = """
import importlib, json, sys
forbidden = %r
def bad():
    return sorted(k for k in sys.modules if k.split(".")[0] in forbidden)
culprits = {}
for m in sys.argv[1:]:
    before = set(bad())
    importlib.import_module(m)
    if m == "wmr_lab.lab.registry":
        importlib.import_module(m).all_lessons()
    new = sorted({k.split(".")[0] for k in set(bad()) - before})
    if new:
        culprits[m] = new
print(json.dumps(culprits))
"""


def forbidden_imports(modules: list[str]) -> dict[str, list[str]]:
    """{module: forbidden modules its import loaded first} in a fresh interpreter."""
    proc = subprocess.run(
        [sys.executable, "-c", PROBE % (WEB_STACK,), *modules],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, f"importing {modules} failed:\n{proc.stderr}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_pure_modules_found() -> None:
    assert "wmr_lab.lab.lesson" in PURE and "wmr_lab.physics.kinematics" in PURE
    assert any(n.startswith("lessons.") for n in PURE)


def test_pure_modules_load_no_web_stack() -> None:
    """Every physics, lab and view module, every lesson, then the registry loading them all."""
    culprits = forbidden_imports([*PURE, "wmr_lab.lab.registry"])
    assert not culprits, f"these imports loaded viser/fastapi: {culprits}"
