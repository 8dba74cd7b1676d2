"""The import graph points one way: models <- systems <- diagrams/shared <- each paper's
builders (scenario, diagram) <- that paper's experiments <- commands.

Walks every module's ``import`` statements (ast, nothing imported) and fails on
an import from a lower layer to a higher one, on an import circle, on an import
between the two papers' rooms (they meet only in ``shared``), and on
function-level imports between the project's own modules outside the command
shells (which may defer their heavy imports until they run).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Folder -> installed package (pyproject's package-dir).
FOLDERS = {"systems": "intentsim.systems", "diagrams": "intentsim.diagrams",
           "models": "intentsim.models"}
PAPERS = ("prosthesis", "teleop")
#: A paper's builders: what its experiments and commands build a diagram with.
BUILDERS = ("scenario", "diagram")
#: Layers from the ground up (see :func:`layer`).
LAYERS = ("intentsim.models", "intentsim.systems", "intentsim.diagrams.shared",
          "builders", "experiments", "intentsim.diagrams.commands")


def _modules() -> dict[str, Path]:
    found = {}
    for folder, package in FOLDERS.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            parts = list(path.relative_to(ROOT / folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join([package, *parts])] = path
    return found


MODULES = _modules()


def room(module: str) -> str | None:
    """The paper whose room of diagrams/ holds ``module``, or None."""
    parts = module.split(".")
    if parts[:2] == ["intentsim", "diagrams"] and len(parts) > 2 and parts[2] in PAPERS:
        return parts[2]
    return None


def layer(module: str) -> int:
    if room(module):
        parts = module.split(".")
        return LAYERS.index("builders" if len(parts) > 3 and parts[3] in BUILDERS
                            else "experiments")
    found = [i for i, prefix in enumerate(LAYERS)
             if module == prefix or module.startswith(prefix + ".")]
    assert found or module == "intentsim.diagrams", f"{module} is in no layer"
    return max(found, default=LAYERS.index("intentsim.diagrams.shared"))


def _resolve(name: str) -> str | None:
    """The project module an imported name lives in (a package's submodule or the package)."""
    while name:
        if name in MODULES:
            return name
        name = name.rpartition(".")[0]
    return None


def project_imports(module: str) -> list[tuple[str, int, bool]]:
    """(imported project module, line, at function level) for each import in ``module``."""
    tree = ast.parse(MODULES[module].read_text())
    out = []

    def visit(node, nested):
        for child in ast.iter_child_nodes(node):
            inner = nested or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef))
            names = []
            if isinstance(child, ast.Import):
                names = [a.name for a in child.names]
            elif isinstance(child, ast.ImportFrom) and child.module and child.level == 0:
                names = [f"{child.module}.{a.name}" for a in child.names]
            for name in names:
                target = _resolve(name)
                if target is not None and target != module:
                    out.append((target, child.lineno, nested))
            visit(child, inner)

    visit(tree, False)
    return out


def test_the_walk_sees_the_tree():
    assert "intentsim.systems.prosthesis.scene" in MODULES
    assert "intentsim.diagrams.commands.cli" in MODULES
    assert any(t == "intentsim.systems.prosthesis.scene"
               for t, _, _ in project_imports("intentsim.diagrams.prosthesis.diagram"))
    d = "intentsim.diagrams."
    assert layer(d + "teleop.scenario") < layer(d + "teleop.evaluation")
    assert layer(d + "shared.compute") < layer(d + "prosthesis.diagram")


ROOMS = ("intentsim.diagrams.prosthesis", "intentsim.diagrams.teleop",
         "intentsim.diagrams.shared", "intentsim.diagrams.commands")


@pytest.mark.parametrize("module", sorted(m for m in MODULES
                                          if m.startswith("intentsim.diagrams.")))
def test_every_diagrams_module_is_in_one_room(module):
    """diagrams/ is by paper, as systems/ is: nothing lies loose beside the rooms."""
    assert sum(module == r or module.startswith(r + ".") for r in ROOMS) == 1, module


@pytest.mark.parametrize("module", sorted(m for m in MODULES
                                          if m.startswith("intentsim.diagrams.")))
def test_the_papers_rooms_meet_only_in_shared(module):
    """No import from diagrams/prosthesis into diagrams/teleop or back; shared imports
    neither (the commands are where both papers' experiments meet)."""
    mine = room(module)
    for target, line, _ in project_imports(module):
        theirs = room(target)
        if module.startswith("intentsim.diagrams.shared"):
            assert theirs is None, f"{module}:{line} (shared) imports {target}"
        elif mine is not None:
            assert theirs in (None, mine), f"{module}:{line} imports {target}"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_import_points_up(module):
    upward = [(t, line) for t, line, _ in project_imports(module) if layer(t) > layer(module)]
    assert upward == [], f"{module} imports a higher layer: {upward}"


COMMANDS_LAYER = LAYERS.index("intentsim.diagrams.commands")
BELOW_COMMANDS = sorted(m for m in MODULES if layer(m) < COMMANDS_LAYER)


@pytest.mark.parametrize("module", BELOW_COMMANDS)
def test_no_function_level_project_imports(module):
    nested = [(t, line) for t, line, inner in project_imports(module) if inner]
    assert nested == [], f"{module} imports project modules inside functions: {nested}"


def test_systems_domains_meet_only_in_shared():
    """A prosthesis system never imports a teleop one and vice versa; shared imports neither."""
    domains = ("intentsim.systems.prosthesis", "intentsim.systems.teleop")
    for module in MODULES:
        for target, line, _ in project_imports(module):
            for mine in domains + ("intentsim.systems.shared",):
                if module.startswith(mine + "."):
                    others = [d for d in domains if d != mine]
                    assert not any(target.startswith(d + ".") for d in others), \
                        f"{module}:{line} imports {target}"


def test_no_import_circle():
    graph = {m: {t for t, _, _ in project_imports(m)} for m in MODULES}
    state: dict[str, int] = {}  # 1: on the stack, 2: done

    def visit(node, path):
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycle = path[path.index(nxt):] + [nxt]
                pytest.fail("import circle: " + " -> ".join(cycle))
            if nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])


def test_help_imports_no_command_module():
    """``intentsim --help`` builds its parser without importing a command (or pydrake)."""
    import subprocess
    import sys

    code = ("import sys; from intentsim.diagrams.commands import cli; cli.build_parser(['--help']);"
            "heavy = [m for m in sys.modules if m.startswith(('pydrake', 'scipy', "
            "'intentsim.diagrams.commands.', 'intentsim.diagrams.prosthesis', "
            "'intentsim.diagrams.teleop', 'intentsim.diagrams.shared'))"
            " and m != 'intentsim.diagrams.commands.cli'];"
            "print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
