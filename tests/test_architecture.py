"""The shape of the code: no import circle in derive/ or validate/, small modules, stage folders
that say what they consume and produce, leaf modules that stay leaves, and one home for the
compiler flags. The import graph is read statically from every import statement, including
the ones inside functions (where the circles used to hide)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("derive", "validate", "tsa_triad")
MAX_LINES = 400
LEAVES = (
    "derive.constants",
    "derive.codegen.config",
    "derive.codegen.stamp",
    "derive.codegen.jinja_env",
    "derive.codegen.c_literals",
    "derive.codegen.toolchain",
    "derive.resources",
    "derive.staging",
)


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def _type_only(tree: ast.AST) -> set[int]:
    """ids of the nodes under ``if TYPE_CHECKING:``: imports for annotations, which never run."""
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            out.update(id(n) for stmt in node.body for n in ast.walk(stmt))
    return out


def imports_of(name: str, path: Path, known: set[str]) -> set[str]:
    """Every module of ``known`` that ``name`` (at ``path``) imports explicitly, anywhere in the file but
    under ``if TYPE_CHECKING:`` (annotations only: no run-time dependency)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    tree = ast.parse(path.read_text())
    type_only = _type_only(tree)
    for node in ast.walk(tree):
        if id(node) in type_only:
            continue
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in known else mod for a in node.names]
        else:
            continue
        out.update(t for t in targets if t in known and t != name)
    return out


def import_graph() -> dict[str, set[str]]:
    mods = modules()
    known = set(mods)
    return {name: imports_of(name, path, known) for name, path in mods.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_cycle_detector_finds_a_planted_circle():
    # The old circle: bundle -> codegen (stamp), codegen -> bundle (template_context).
    graph = {"a.bundle": {"a.codegen"}, "a.codegen": {"a.bundle", "a.export"}, "a.export": set()}
    assert cycles(graph) == [["a.bundle", "a.codegen"]]
    assert cycles({"x": {"y"}, "y": set()}) == []


def test_graph_sees_imports_inside_functions(tmp_path):
    src = tmp_path / "m.py"
    src.write_text("def f():\n    from .other import thing\n    return thing\n")
    assert imports_of("pkg.m", src, {"pkg.m", "pkg.other"}) == {"pkg.other"}
    src.write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .other import Thing\n")
    assert imports_of("pkg.m", src, {"pkg.m", "pkg.other"}) == set()  # annotations only


def test_every_relative_import_resolves():
    """A moved module leaves no import behind that only fails when its function runs."""
    mods = modules()
    known = set(mods)
    missing = []
    for name, path in mods.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
                if mod not in known:
                    missing.append(f"{path.relative_to(ROOT)}:{node.lineno} {mod}")
            elif isinstance(node, (ast.Import, ast.ImportFrom)) and not getattr(node, "level", 0):
                for mod in (
                    [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
                ):
                    if mod.split(".")[0] in PACKAGES and mod not in known:
                        missing.append(f"{path.relative_to(ROOT)}:{node.lineno} {mod}")
    assert missing == []


def test_no_import_cycle_in_derive_or_validate():
    graph = import_graph()
    assert len(graph) > 40  # the walk found the packages
    assert cycles(graph) == []


@pytest.mark.parametrize("leaf", LEAVES)
def test_leaf_modules_import_nothing_of_the_package(leaf):
    deps = import_graph()[leaf]
    # "derive" itself: the version string; derive.resources (a leaf): where the templates are
    assert deps <= {"derive", "derive.resources"} - {leaf}, f"{leaf} imports {sorted(deps)}"


def test_stage_rules():
    graph = import_graph()
    for name, deps in graph.items():
        if name.startswith("derive.model"):
            assert not any(
                d.startswith(
                    (
                        "derive.codegen",
                        "derive.targets",
                        "derive.functions",
                        "derive.generate",
                        "derive.synthesis",
                    )
                )
                for d in deps
            ), (name, deps)
        if name.startswith("derive.codegen"):  # helpers of every target: leaves and what builds on leaves
            assert deps <= {"derive", "derive.codegen", *LEAVES}, (name, deps)
        if name.startswith("derive"):
            assert not any(d.startswith("validate") for d in deps), (name, deps)
        if name.startswith("validate.loop"):
            assert not any(d.startswith(("validate.experiments", "validate.report")) for d in deps), (
                name,
                deps,
            )


# What validate/loop may read of the symbolic model: numbers of the design, never the algebra the generated C
# comes from (the allocation, the control law, the feedforward, the dynamics): the reference that checks the C
# implements C1-C4 and the selection from the paper's definitions (validate/loop/selection.py).
# The synthesis in one direction: the linear model, the evaluator on it and where it looks, the refusal's
# reasons, then the search and the reports of the evaluator's numbers (the certificate, the arm's), which
# do not call each other, then the entry points. A module imports only from layers before its own.
SYNTHESIS_LAYERS = (
    ("loop_types",),
    ("loop_functions",),
    ("closed_loop",),
    ("release",),  # the linearised loop released from rest (criterion 4)
    ("criteria",),
    ("operating",),
    ("refusal",),
    ("tuning", "certificate", "coupled"),  # the search and the reports, each on the evaluator alone
    ("arm_gains",),
    ("resolve",),
    ("pin",),
)


def test_the_synthesis_runs_in_one_direction():
    """derive/synthesis: model -> evaluator -> search -> certificate; no module reaches forward (its
    imports, in functions too, only go to earlier layers of SYNTHESIS_LAYERS), and every module has a
    layer."""
    layer = {f"derive.synthesis.{m}": i for i, names in enumerate(SYNTHESIS_LAYERS) for m in names}
    graph = import_graph()
    ours = {n for n in graph if n.startswith("derive.synthesis.")}
    assert ours == set(layer), sorted(ours ^ set(layer))
    forward = [
        f"{n} imports {t}"
        for n in sorted(ours)
        for t in sorted(graph[n])
        if t in layer and layer[t] >= layer[n]
    ]
    assert forward == []


LOOP_MODEL_NUMBERS = {"derive.model.plant_numbers", "derive.model.regressor", "derive.model.imu_estimator"}


def test_the_harness_loop_reads_numbers_of_the_model_not_its_algebra():
    graph = import_graph()
    loop = {name: deps for name, deps in graph.items() if name.startswith("validate.loop")}
    assert "validate.loop.reference" in loop and "validate.loop.selection" in loop
    for name, deps in loop.items():
        model = {d for d in deps if d == "derive.model" or d.startswith("derive.model.")}
        assert model <= LOOP_MODEL_NUMBERS, (name, sorted(model - LOOP_MODEL_NUMBERS))
        assert not any(d.startswith(("derive.functions", "derive.synthesis")) for d in deps), (name, deps)


@pytest.mark.parametrize(
    "path",
    sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")),
    ids=lambda p: str(p.relative_to(ROOT)),
)
def test_module_size(path):
    assert len(path.read_text().splitlines()) <= MAX_LINES


@pytest.mark.parametrize(
    "init",
    sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("__init__.py") if p.parent.name != "derive"),
    ids=lambda p: str(p.relative_to(ROOT)),
)
def test_every_stage_says_what_it_consumes_and_produces(init):
    doc = ast.get_docstring(ast.parse(init.read_text())) or ""
    assert re.search(r"consume", doc, re.I) and re.search(r"produce", doc, re.I), init


def test_compiler_flags_have_one_home():
    """The target and warning flags are spelled out only in derive/codegen/toolchain.py."""
    home = ROOT / "derive" / "codegen" / "toolchain.py"
    spelled = re.compile(r"-mfpu=|-Wdouble-promotion|-Wpedantic|-mfloat-abi")
    offenders = [
        str(p.relative_to(ROOT))
        for d in ("derive", "validate", "tests", "bench")
        for p in (ROOT / d).rglob("*.py")
        if p != home and spelled.search(p.read_text()) and p != Path(__file__).resolve()
    ]
    assert offenders == []
