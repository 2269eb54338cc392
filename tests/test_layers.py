"""The house's rules, checked on the source: each top-level folder is one layer, no module
imports from a layer above its own or from a sibling package of its own layer (at module
level or inside a function), there are no import cycles, and the I/O libraries stay in
the modules named for them."""

import ast
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "cloverleaf"  # the one import package; its subpackages are the design card's folders (symlinks)
# a module's layer is its subpackage's; the package's own modules are the application (3)
LAYERS = {"kernel": 0, "protocol": 1, "coordinator": 1, "agents": 2, "sim": 2, "app": 3}
# third-party I/O libraries and the only modules allowed to import them
ONLY_IN = {
    "zenoh": {"cloverleaf.protocol.zenoh_transport"},
    "pymavlink": {"cloverleaf.protocol.mavlink.connection", "cloverleaf.protocol.mavlink.modes",
                  "cloverleaf.sim.ardupilot.endpoint", "cloverleaf.sim.ardupilot.commands",
                  "cloverleaf.sim.ardupilot.telemetry", "cloverleaf.sim.ardupilot.services",
                  "cloverleaf.sim.ardupilot.streams", "cloverleaf.sim.ardupilot.mission_protocol",
                  "cloverleaf.sim.ardupilot.rover", "cloverleaf.sim.ardupilot.mount_commands"},
    "matplotlib": {"cloverleaf.sim.reporting.plot", "cloverleaf.sim.reporting.report"},
}
MAX_LINES = 300


def modules() -> dict[str, Path]:
    out = {}
    for dirpath, _dirs, files in os.walk(PACKAGE, followlinks=True):
        for f in sorted(files):
            if not f.endswith(".py"):
                continue
            path = Path(dirpath) / f
            parts = ("cloverleaf", *path.relative_to(PACKAGE).with_suffix("").parts)
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


def layer_of(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else "app"


def imports(path: Path, known: set[str]) -> list[tuple[str, int]]:
    """(imported module, line) for every import statement anywhere in the file; a
    `from X import Y` that names a submodule counts as an import of X.Y."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}:{node.lineno}: relative import"
            base = node.module or ""
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.append((sub if sub in known else base, node.lineno))
    return found


MODULES = modules()
GRAPH = {m: [(i, line) for i, line in imports(p, set(MODULES))] for m, p in MODULES.items()}


def test_the_walker_sees_function_level_imports():
    # cloverleaf.commands imports the heavy modules inside its commands
    assert any(i == "cloverleaf.processes" for i, _ in GRAPH["cloverleaf.commands"])


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_import_reaches_up_or_sideways(module):
    mine = layer_of(module)
    for imported, line in GRAPH[module]:
        if imported.split(".")[0] != "cloverleaf" or imported == "cloverleaf":
            continue
        top = layer_of(imported)
        if top == mine:
            continue
        assert LAYERS[top] < LAYERS[mine], (
            f"{MODULES[module].relative_to(ROOT)}:{line}: {module} (layer {LAYERS[mine]}) imports {imported} "
            f"(layer {LAYERS[top]}): a module may import only from layers below its own")


def test_no_import_cycles():
    ours = {m: sorted({i for i, _ in edges if i in MODULES and i != m}) for m, edges in GRAPH.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for n in ours[m]:
            if state.get(n) == 1:
                raise AssertionError("import cycle: " + " -> ".join([*stack[stack.index(n):], n]))
            if n not in state:
                visit(n)
        stack.pop()
        state[m] = 2

    for m in ours:
        if m not in state:
            visit(m)


@pytest.mark.parametrize("library", sorted(ONLY_IN))
def test_io_libraries_stay_in_their_modules(library):
    users = {m for m, edges in GRAPH.items() if any(i.split(".")[0] == library for i, _ in edges)}
    assert users <= ONLY_IN[library], f"{library} imported by {sorted(users - ONLY_IN[library])}"
    assert not any(layer_of(m) == "kernel" for m in users)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_over_300_lines(module):
    n = len(MODULES[module].read_text().splitlines())
    assert n <= MAX_LINES, f"{MODULES[module].relative_to(ROOT)} has {n} lines"


def test_tests_and_benchmarks_stay_short_too():
    long = {str(p.relative_to(ROOT)): n for p in [*ROOT.glob("tests/*.py"), *ROOT.glob("benchmarks/*.py")]
            if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long


def test_nothing_outside_the_one_package():
    """Every module of the design card's folders is reached through `cloverleaf` (a
    folder that is not linked into the package would install nothing)."""
    for folder in ("kernel", "protocol", "coordinator", "agents", "sim"):
        assert (PACKAGE / folder).resolve() == (ROOT / folder).resolve(), f"cloverleaf/{folder} is not {folder}/"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_private_name_crosses_a_module(module):
    """A name starting with `_` is its module's own: nobody imports it."""
    for node in ast.walk(ast.parse(MODULES[module].read_text())):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("cloverleaf"):
            private = [a.name for a in node.names if a.name.startswith("_")]
            assert not private, f"{module}:{node.lineno} imports {private} from {node.module}"
