"""The layers point down only (shared DESIGN.md), stated as folder rules and read from every import
statement of the sources, those inside functions included."""
import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).parents[1]

SHELL = ("evtol_planner.ros", "evtol_planner.cli", "sim_node")
# what the sim node may take from the ROS shell: the plumbing both nodes share
SHARED_ROS_PLUMBING = ("evtol_planner.ros.names", "evtol_planner.ros.spin", "evtol_planner.ros.diagnostics")
ROS_CLIENT = ("rclpy",)
# below everything but itself: the physics imports only physics and the file helpers
PHYSICS_MAY_IMPORT = ("evtol_planner.model", "evtol_planner.io")


def _within(module: str, prefixes) -> bool:
    return any(module == p or module.startswith(p + ".") for p in prefixes)


def module_name(path: Path, root: Path) -> str:
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path, root: Path, known: set[str]):
    """Every module a file imports (relative imports resolved), at any depth of the file;
    ``from pkg import name`` counts as ``pkg.name`` where that is a module of the project, else
    as ``pkg``."""
    name = module_name(path, root)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parts + ([node.module] if node.module else []))
            modules = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in known]
            yield from modules or [base]


def import_graph(root: Path, packages=("evtol_planner", "sim_node")) -> dict[str, set[str]]:
    files = [p for pkg in packages for p in (root / pkg).rglob("*.py")]
    known = {module_name(p, root) for p in files}
    return {module_name(p, root): set(imports_of(p, root, known)) for p in files}


def violations(graph: dict[str, set[str]]) -> list[str]:
    """Every import that breaks a folder rule, as ``importer -> imported: rule``."""
    found = []
    for importer, imported in sorted(graph.items()):
        in_shell = _within(importer, SHELL)
        for m in sorted(imported):
            if _within(m, ROS_CLIENT) and not in_shell:
                found.append(f"{importer} -> {m}: no rclpy outside the ROS shell, sim_node and the CLI")
            if not in_shell and _within(m, SHELL):
                found.append(f"{importer} -> {m}: the library never imports the shell")
            if (_within(importer, ("sim_node",)) and _within(m, SHELL) and not _within(m, ("sim_node",))
                    and not _within(m, SHARED_ROS_PLUMBING)):
                found.append(f"{importer} -> {m}: sim_node imports the library (and the nodes' shared plumbing) only")
            if (_within(importer, ("evtol_planner.model",)) and _within(m, ("evtol_planner",))
                    and not _within(m, PHYSICS_MAY_IMPORT)):
                found.append(f"{importer} -> {m}: the physics imports nothing above it")
    return found + [f"cycle: {' -> '.join(c)}" for c in cycles(graph)]


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import cycles between the project's modules (a package's own __init__ aside), each
    once, as the path that closes it."""
    edges = {a: {b for b in bs if b in graph and b != a and not a.startswith(b + ".")} for a, bs in graph.items()}
    found, state = [], {}

    def visit(node, path):
        state[node] = "open"
        for nxt in sorted(edges[node]):
            if state.get(nxt) == "open":
                found.append(path[path.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = "done"

    for start in sorted(edges):
        if start not in state:
            visit(start, [start])
    return found


def test_the_project_keeps_every_folder_rule():
    assert violations(import_graph(ROOT)) == []


def test_the_rules_catch_an_upward_import_and_a_cycle(tmp_path):
    """The rules are not vacuous: a synthetic tree with one import of each forbidden kind,
    inside functions too, gives one violation per kind."""
    files = {
        "evtol_planner/__init__.py": "",
        "evtol_planner/model/__init__.py": "",
        "evtol_planner/model/bem.py": "def f():\n    from evtol_planner.ocp import problem\n",
        "evtol_planner/ocp/__init__.py": "",
        "evtol_planner/ocp/problem.py": "from ..model import bem\n",
        "evtol_planner/plan.py": "def f():\n    import rclpy\n    from evtol_planner.ros import node\n",
        "evtol_planner/ros/__init__.py": "",
        "evtol_planner/ros/node.py": "import rclpy\nfrom evtol_planner import plan\n",
        "evtol_planner/ros/names.py": "",
        "sim_node/__init__.py": "",
        "sim_node/node.py": "from evtol_planner.ros import names, node\n",
    }
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    found = violations(import_graph(tmp_path))
    assert "evtol_planner.model.bem -> evtol_planner.ocp.problem: the physics imports nothing above it" in found
    assert "evtol_planner.plan -> rclpy: no rclpy outside the ROS shell, sim_node and the CLI" in found
    assert "evtol_planner.plan -> evtol_planner.ros.node: the library never imports the shell" in found
    assert ("sim_node.node -> evtol_planner.ros.node: sim_node imports the library (and the nodes' shared "
            "plumbing) only") in found
    assert not any("sim_node.node -> evtol_planner.ros.names" in v for v in found)
    assert any(v.startswith("cycle: ") and "evtol_planner.model.bem" in v and "evtol_planner.ocp.problem" in v
               for v in found)
    assert any(v.startswith("cycle: ") and "evtol_planner.plan" in v and "evtol_planner.ros.node" in v for v in found)


def test_the_import_reader_sees_the_projects_imports():
    graph = import_graph(ROOT)
    assert "evtol_planner.model.symbolic" in graph["evtol_planner.sim.kernel"]
    assert "evtol_planner.ocp.layout" in graph["evtol_planner.ocp.problem"]
    assert "evtol_planner.closed_loop.guidance" in graph["evtol_planner.ros.node"]   # the node uses the library
    assert "evtol_planner.ros.names" in graph["sim_node.node"]                      # from pkg import module


def test_at_most_ten_modules_at_the_top_of_the_package():
    assert len(list((ROOT / "evtol_planner").glob("*.py"))) <= 10


def test_the_request_and_the_cli_load_without_casadi():
    code = "import sys, evtol_planner.request, evtol_planner.cli, evtol_planner.io; print('casadi' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "False"
