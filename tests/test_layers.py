"""The layer order of ../shared/DESIGN.md: a module imports its own layer and those below only."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "mvlab"
LAYERS = {
    "record": 0, "views": 0, "learn": 0, "sim": 0,
    "data": 1, "models": 1,
    "grasp": 2,
    "inspect": 3,
    "episodes": 4,
    "run": 5,
}
# pybullet belongs to the simulator and the loops that drive it, not to the pure grasp maths
SIMULATOR_FREE = ("grasp", "views", "models", "learn", "record")


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, dotted name) of every absolute import in a module, function-level ones included."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
    return found


def _modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def test_every_subpackage_has_a_layer():
    rooms = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert rooms <= set(LAYERS), f"subpackages without a layer: {sorted(rooms - set(LAYERS))}"


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_upward_import(path):
    parts = path.relative_to(PACKAGE).parts
    if len(parts) < 2:
        return
    own = LAYERS[parts[0]]
    upward = [f"line {line}: {name}" for line, name in _imports(path)
              if name.split(".")[0] == "mvlab" and len(name.split(".")) > 1
              and LAYERS.get(name.split(".")[1], -1) > own]
    assert not upward, f"{'/'.join(parts)} (layer {own}) imports a higher layer: {upward}"


@pytest.mark.parametrize("room", SIMULATOR_FREE)
def test_pure_layers_do_not_import_pybullet(room):
    users = [f"{p.relative_to(PACKAGE)}:{line}" for p in (PACKAGE / room).rglob("*.py")
             for line, name in _imports(p) if name.split(".")[0] == "pybullet"]
    assert not users, f"mvlab/{room} imports pybullet: {users}"


def test_the_check_finds_an_upward_import(tmp_path):
    module = tmp_path / "bad.py"
    module.write_text("def f():\n    from mvlab.run.app import main\n")
    assert _imports(module) == [(2, "mvlab.run.app")]


def test_task_modules_do_not_import_each_other():
    tasks = PACKAGE / "run" / "tasks"
    crossing = [f"{p.name}:{line} {name}" for p in tasks.glob("*.py")
                for line, name in _imports(p) if name.startswith("mvlab.run.tasks.")]
    crossing += [f"{p.relative_to(PACKAGE)}:{line} {name}" for p in (PACKAGE / "run").glob("*.py")
                 for line, name in _imports(p) if name.startswith("mvlab.run.tasks.")]
    assert not crossing, f"shared wiring belongs in mvlab/run/*.py, not a task module: {crossing}"
