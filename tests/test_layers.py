"""The package's layers (docs/architecture.md, "Layers"): every module of warpdem and coupling has
a layer, and imports only from its own layer or below, with no cycle; imports inside functions
only for the optional packages. The test parses the source (imports inside functions included)
and names each import that breaks the rule."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# layer of each module, by the longest matching prefix
LAYERS = {
    # 0: no warpdem imports
    "warpdem._version": 0, "warpdem.errors": 0, "warpdem.constants": 0, "warpdem.budget": 0,
    "warpdem.progress": 0,
    # 1: the host description, NumPy only (never warp)
    "warpdem.analysis": 1, "warpdem.scene": 1, "warpdem.shapes.superquadric.shape": 1,
    "warpdem.walls.mesh.io": 1, "warpdem.walls.mesh.shapes": 1, "warpdem.contact.params": 1,
    "warpdem.contact.timestep": 1, "warpdem.contact.law": 1,
    # 2: Warp function factories (warp and layers 0-1's constants; never a Scene)
    "warpdem.contact": 2, "warpdem.shapes": 2, "warpdem.walls": 2, "warpdem.engine.status": 2,
    "warpdem.shapes.superquadric.pair_pass": 3,  # (the superquadric pair solve's kernels, tuned like the step's)
    # 3: the engine: model and state on the device, detection, the step, the solver, the specimen controls
    "warpdem.engine": 3, "warpdem.specimen.box": 3, "warpdem.specimen.cell": 3,
    # 4: the facade and what reads or writes it
    "warpdem.simulation": 4, "warpdem.contact_reports": 4, "warpdem.readouts": 4, "warpdem.safety": 4, "warpdem.io": 4, "coupling": 4,
    # 5: workflows and applications
    "warpdem.specimen": 5, "warpdem.parallel": 5, "warpdem.apps": 5, "warpdem.__main__": 5, "warpdem": 5,
}
OPTIONAL = ("h5py", "meshio", "jax", "jax_cfd", "mpi4py", "matplotlib", "coupling", "scipy", "tomli")


def layer_of(module: str) -> int:
    best = max((p for p in LAYERS if module == p or module.startswith(p + ".")), key=len)
    return LAYERS[best]


def modules() -> dict:
    out = {}
    for top in ("warpdem", "coupling"):
        for path in sorted((ROOT / top).rglob("*.py")):
            name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
            out[name.removesuffix(".__init__")] = path
    return out


def imports(name: str, path: Path, known: dict):
    """(target module, line, inside a function) for each import of ``path``."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    tree = ast.parse(path.read_text())
    inside = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            inside.update(id(n) for n in ast.walk(node) if n is not node)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1] + ([base] if base else []))
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
        else:
            continue
        for target in targets:
            yield target, node.lineno, id(node) in inside


def violations():
    known = modules()
    found, edges = [], {}
    for name, path in known.items():
        own = layer_of(name)
        for target, line, in_function in imports(name, path, known):
            where = f"{path.relative_to(ROOT)}:{line}"
            top = target.split(".")[0]
            ours = top in ("warpdem", "coupling")
            if in_function and top not in OPTIONAL:
                found.append(f"{where}: imports {target} inside a function (only optional packages may be)")
            if top == "warp" and own <= 1 and name != "warpdem.budget":
                found.append(f"{where}: layer {own} ({name}) imports warp")
            if not ours or (top == "coupling" and not name.startswith("coupling")):
                continue  # (warpdem reaching coupling: an optional package, inside a function)
            if target not in known:
                target = target.rpartition(".")[0] if target.rpartition(".")[0] in known else target
            if layer_of(target) > own:
                found.append(f"{where}: layer {own} ({name}) imports layer {layer_of(target)} ({target})")
            if target != name and target in known and not (name.startswith("coupling") and target == "warpdem"):
                edges.setdefault(name, set()).add(target)
    # cycles (among the edges above; the package __init__ files excepted as targets: importing a
    # submodule runs its packages' __init__, which is not an edge)
    packages = {n for n, p in known.items() if p.name == "__init__.py"}
    graph = {a: {b for b in bs if b not in packages} for a, bs in edges.items()}
    state, stack = {}, []

    def visit(node):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                found.append("cycle: " + " -> ".join(stack[stack.index(nxt):] + [nxt]))
            elif nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)
    return found


def test_every_module_has_a_layer():
    for name in modules():
        assert layer_of(name) in range(6), name


def test_imports_only_look_down_and_close_no_cycle():
    found = violations()
    assert not found, f"{len(found)} imports break the layer rule:\n" + "\n".join(found)


def test_the_check_catches_an_upward_import(tmp_path, monkeypatch):
    """The rule is live: a layer-1 module importing the simulation is named."""
    fake = tmp_path / "warpdem" / "scene"
    fake.mkdir(parents=True)
    (fake / "bad.py").write_text("from warpdem.simulation import Simulation\n")
    known = {"warpdem.scene.bad": fake / "bad.py", "warpdem.simulation": ROOT / "warpdem/simulation.py"}
    found = list(imports("warpdem.scene.bad", fake / "bad.py", known))
    assert found == [("warpdem.simulation", 1, False)] and layer_of("warpdem.simulation") > layer_of("warpdem.scene.bad")


if __name__ == "__main__":
    for v in violations():
        print(v)
    pytest.main([__file__])
