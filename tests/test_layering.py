"""The parts and which may import which, as docs/architecture.md's table says: the test
reads the table and holds every part's imports (function-level ones too) to its row, and
finds no import circle inside a part."""

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ARCHITECTURE = ROOT / "docs" / "architecture.md"


def _rules() -> dict[str, tuple[set[str], set[str] | None]]:
    """docs/architecture.md's table: part -> (first-party parts it may import, the
    third-party libraries it may import: None for any)."""
    rules = {}
    for line in ARCHITECTURE.read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 4 or not cells[0].startswith("`"):
            continue
        allowed = {c.strip(" `") for c in cells[2].split(",")} - {"none"}
        libraries = None if cells[3] == "yes" else set(re.findall(r"`([\w.]+)`", cells[3]))
        rules[cells[0].strip("`")] = (allowed, libraries)
    return rules


RULES = _rules()


def _imports(package: str) -> list[tuple[str, str]]:
    """(file, top-level module) for every absolute import in a package."""
    found = []
    for path in sorted((ROOT / package).rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            found += [(str(path.relative_to(ROOT)), name.split(".")[0]) for name in names]
    return found


def test_the_table_names_every_part() -> None:
    parts = {p.name for p in ROOT.iterdir() if (p / "__init__.py").is_file()} - {"tests"}
    assert set(RULES) == parts, "docs/architecture.md's table and the packages differ"


@pytest.mark.parametrize("part", sorted(RULES))
def test_each_part_imports_only_what_its_row_allows(part: str) -> None:
    allowed, libraries = RULES[part]
    imports = _imports(part)
    assert imports, "no imports found: is the path right?"
    first_party = set(RULES)
    wrong = [(f, m) for f, m in imports if m in first_party and m != part and m not in allowed]
    assert wrong == []
    if libraries is not None:
        foreign = [(f, m) for f, m in imports if m not in first_party
                   and m not in sys.stdlib_module_names and m not in libraries]
        assert foreign == []  # no numpy, pymunk, gymnasium, ...


def test_the_compiled_build_loader_names_no_part() -> None:
    """The builder may read the packages' sources, never import them; and the loader, which
    the firmware asks, holds no module names at all (tests/test_compiled.py)."""
    assert [(f, m) for f, m in _imports("ubot_compiled")
            if m not in ("ubot_compiled", *sys.stdlib_module_names)] == []


def _module_graph(package: str) -> dict[str, set[str]]:
    """Module -> the modules of ``package`` it imports, anywhere in it (function bodies too:
    an import there is a circle waiting for the first call)."""
    graph: dict[str, set[str]] = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        relative = path.relative_to(ROOT).with_suffix("")
        name = ".".join(relative.parts[:-1] if relative.name == "__init__" else relative.parts)
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        targets: set[str] = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                targets.add(node.module)
                targets.update(f"{node.module}.{alias.name}" for alias in node.names)
        graph[name] = {t for t in targets if t.split(".")[0] == package and t != name}
    modules = set(graph)
    return {m: {t for t in ts if t in modules and t != package} for m, ts in graph.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    found, state, stack = [], {}, []

    def visit(node: str) -> None:
        state[node] = "open"
        stack.append(node)
        for target in sorted(graph.get(node, ())):
            if state.get(target) == "open":
                found.append(stack[stack.index(target):] + [target])
            elif target not in state:
                visit(target)
        stack.pop()
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node)
    return found


@pytest.mark.parametrize("package", sorted(RULES))
def test_no_import_circles_within_a_package(package: str) -> None:
    assert _cycles(_module_graph(package)) == []


def test_a_team_server_needs_no_simulator_and_no_rl_library() -> None:
    """The field team server and the team-server part import no simulator (pymunk, numba,
    ubot_env) and no RL library (gymnasium, pettingzoo, torch, stable_baselines3)."""
    code = ("import sys, teamserver.state, teamserver.tuning_session, fieldlink.field_team, "
            "fieldlink.field_robot, fieldlink.vision_udp, fieldlink.game_controller, "
            "fieldlink.game_commands\n"
            "heavy = ('pymunk', 'numba', 'ubot_env', 'gymnasium', 'pettingzoo', 'torch', "
            "'stable_baselines3')\n"
            "print(','.join(m for m in heavy if m in sys.modules))")
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                            text=True, timeout=120, check=True)
    assert result.stdout.strip() == "", f"a team server imported {result.stdout.strip()}"
