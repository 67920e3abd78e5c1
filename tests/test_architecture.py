"""The package's import rules and function lengths, read from the source with ``ast``.

The checker is a set of functions over ``{module name: source}``, so that the tests at the
bottom can feed it a small made-up package with one breach each and see every rule catch it.

Rules (docs/architecture.md):

- no import cycle in the package; imports inside functions count, and so does the lazy table
  ``_LAZY`` of a package's ``__init__`` (names loaded on first use); imports under
  ``if TYPE_CHECKING:`` do not (they never run);
- nothing outside ``cli/`` and ``web/`` imports ``dotpuzzle.cli`` or ``dotpuzzle.web``;
- a stage imports only itself, earlier stages (image < subject < walk < drawing < puzzle) and
  the shared top-level modules; the shared modules import only each other;
- ``puzzle/page.py`` and ``puzzle/book.py`` import nothing of ``image/``, even transitively;
- ``params.py`` imports nothing of ``dotpuzzle``;
- no function is longer than 80 lines from ``def`` to its end.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = "dotpuzzle"
PACKAGE = Path(__file__).resolve().parents[1] / ROOT
STAGES = ("image", "subject", "walk", "drawing", "puzzle")      # the pipeline's order
SHARED = {"params", "errors", "output", "polyline", "timing"}    # top-level, below every stage
FRONTS = ("cli", "web")                                         # only they import themselves
PAGE_MODULES = (f"{ROOT}.puzzle.page", f"{ROOT}.puzzle.book")
PARAMS_MAY_IMPORT: set[str] = set()                             # of ours: nothing
MAX_LINES = 80


# -- reading the package ------------------------------------------------------------------

def read_package(folder=PACKAGE, root=ROOT):
    """Every module below ``folder`` as ``{dotted name: source}``; a package is its __init__."""
    sources = {}
    for file in sorted(folder.rglob("*.py")):
        parts = file.relative_to(folder).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        sources[".".join((root,) + parts)] = file.read_text()
    return sources


def _is_package(name, sources):
    return any(m.startswith(name + ".") for m in sources)


def _resolve(module, level, name, packages):
    """The absolute name of ``from <level dots><name> import ...`` written in ``module``."""
    if level == 0:
        return name
    base = module if module in packages else module.rpartition(".")[0]
    for _ in range(level - 1):
        base = base.rpartition(".")[0]
    return f"{base}.{name}" if name else base


def _type_checking(test):
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _walk(node, kind="module"):
    """(node, kind) for every node below ``node``; kind: "module", "function" or "typing"."""
    for child in ast.iter_child_nodes(node):
        k = kind
        if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)) and k == "module":
            k = "function"
        yield child, k
        if isinstance(child, ast.If) and _type_checking(child.test):
            for sub in child.body:
                yield sub, "typing"
                yield from _walk(sub, "typing")
            for sub in child.orelse:
                yield sub, k
                yield from _walk(sub, k)
            continue
        yield from _walk(child, k)


def imports(sources):
    """``{module: [(imported module, line, kind), ...]}``: the package's own imports only.

    ``from .x import y`` names the module ``x.y`` when that is a module, else ``x``.
    A module is a package when another module lies below it.
    """
    packages = {m for m in sources if _is_package(m, sources)}
    found = {}
    for module, source in sources.items():
        tree = ast.parse(source, filename=module)
        edges = []
        for node, kind in _walk(tree):
            if isinstance(node, ast.Import):
                edges += [(a.name, node.lineno, kind) for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                target = _resolve(module, node.level, node.module or "", packages)
                for a in node.names:
                    sub = f"{target}.{a.name}"
                    edges.append((sub if sub in sources else target, node.lineno, kind))
            elif isinstance(node, ast.Call) and _is_import_module(node):
                name = node.args[0].value
                level = len(name) - len(name.lstrip("."))
                edges.append((_resolve(module, level, name[level:], packages), node.lineno,
                              "function"))
        if module in packages:
            edges += _lazy_table(tree, module)
        found[module] = [e for e in edges if e[0] == ROOT or e[0].startswith(ROOT + ".")]
    return found


def _is_import_module(call):
    f = call.func
    name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
    return name == "import_module" and call.args and isinstance(call.args[0], ast.Constant) \
        and isinstance(call.args[0].value, str)


def _lazy_table(tree, package):
    """A package's ``_LAZY = {"submodule": (names...)}``: imports made on first use."""
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "_LAZY" for t in node.targets) \
                and isinstance(node.value, ast.Dict):
            return [(f"{package}.{k.value}", k.lineno, "function") for k in node.value.keys
                    if isinstance(k, ast.Constant) and isinstance(k.value, str)]
    return []


# -- the rules: each returns a list of breaches, one line each -----------------------------

def _runtime(graph):
    return {m: sorted({t for t, _, kind in edges if kind != "typing" and t in graph})
            for m, edges in graph.items()}


def find_cycles(graph):
    """One cycle per strongly connected component of the runtime imports (Tarjan)."""
    adj = _runtime(graph)
    index, low, stack, on, comps = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in adj[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or v in adj[v]:
                comps.append(comp)

    for v in sorted(adj):
        if v not in index:
            visit(v)
    return [_cycle_in(sorted(c), adj) for c in comps]


def _cycle_in(comp, adj):
    """A shortest cycle through the first module of a strongly connected component."""
    inside = set(comp)
    start = comp[0]
    came = {start: None}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in adj[v]:
                if w == start:
                    path = [v]
                    while came[path[-1]] is not None:
                        path.append(came[path[-1]])
                    return path[::-1] + [start]
                if w in inside and w not in came:
                    came[w] = v
                    nxt.append(w)
        frontier = nxt
    return comp


def _where(edge_list, target):
    return ", ".join(f"line {line} ({kind})" for t, line, kind in edge_list if t == target)


def _top(module):
    """The first part below the package: "image" for dotpuzzle.image.load."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def check_cycles(graph):
    return ["import cycle: " + " -> ".join(c) for c in find_cycles(graph)]


def check_fronts(graph):
    out = []
    for module, edges in graph.items():
        if _top(module) in FRONTS:
            continue
        for target in sorted({t for t, _, _ in edges if _top(t) in FRONTS}):
            out.append(f"{module} imports {target} ({_where(edges, target)}): only "
                       f"{'/ and '.join(FRONTS)}/ may")
    return out


def check_stages(graph):
    out = []
    for module, edges in graph.items():
        top = _top(module)
        if top in STAGES:
            rank = STAGES.index(top)
            allowed = lambda t: (_top(t) in STAGES and STAGES.index(_top(t)) <= rank) \
                or _top(t) in SHARED  # noqa: E731
            why = f"stage {top} may import only {', '.join(STAGES[:rank + 1])} and the shared modules"
        elif top in SHARED:
            allowed = lambda t: _top(t) in SHARED  # noqa: E731
            why = "a shared module may import only shared modules"
        else:
            continue
        for target in sorted({t for t, _, _ in edges if not allowed(t)}):
            out.append(f"{module} imports {target} ({_where(edges, target)}): {why}")
    return out


def _reach(graph, module):
    """Every module ``module`` imports, directly or not, with the chain that reaches it."""
    chain = {module: [module]}
    todo = [module]                     # breadth first: the shortest chain is the one shown
    while todo:
        v = todo.pop(0)
        for t, _, _ in graph.get(v, []):
            if t not in chain:
                chain[t] = chain[v] + [t]
                todo.append(t)
    return chain


def check_page_without_image(graph):
    out = []
    for page in PAGE_MODULES:
        if page not in graph:
            continue
        for target, chain in sorted(_reach(graph, page).items()):
            if _top(target) == "image":
                out.append(f"{page} needs image processing: {' -> '.join(chain)}")
    return out


def check_params(graph):
    edges = graph.get(f"{ROOT}.params", [])
    return [f"{ROOT}.params imports {t} (line {line}): params.py imports nothing of ours"
            for t, line, _ in edges if t not in PARAMS_MAY_IMPORT]


def long_functions(sources, limit=MAX_LINES):
    """``[(module, qualified name, first line, lines)]`` of every function over ``limit``."""
    out = []
    for module, source in sources.items():
        tree = ast.parse(source, filename=module)

        def visit(node, prefix):
            for child in ast.iter_child_nodes(node):
                name = prefix
                if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    name = f"{prefix}{child.name}"
                    lines = child.end_lineno - child.lineno + 1     # from `def`, decorators not
                    if lines > limit:
                        out.append((module, name, child.lineno, lines))
                    name += "."
                elif isinstance(child, ast.ClassDef):
                    name = f"{prefix}{child.name}."
                visit(child, name)
        visit(tree, "")
    return out


def check_lengths(sources):
    return [f"{m}.{f} (line {line}) is {n} lines long; the limit is {MAX_LINES}"
            for m, f, line, n in long_functions(sources)]


GRAPH_RULES = {
    "cycles": check_cycles,
    "fronts": check_fronts,
    "stages": check_stages,
    "page": check_page_without_image,
    "params": check_params,
}


def breaches(sources):
    """``{rule: [breach, ...]}`` for a package given as ``{module: source}``."""
    graph = imports(sources)
    found = {rule: check(graph) for rule, check in GRAPH_RULES.items()}
    found["lengths"] = check_lengths(sources)
    return found


# -- the package keeps the rules ----------------------------------------------------------

@pytest.fixture(scope="module")
def package():
    sources = read_package()
    return sources, imports(sources)


def test_the_checker_reads_the_real_package(package):
    sources, graph = package
    stages = {_top(m) for m in sources if _top(m) in STAGES and m.count(".") == 1}
    assert len(stages) >= 4, f"stage subpackages: {sorted(stages)}"
    # a module-level, a function-level and a lazy import, all resolved
    api = {t for t, _, _ in graph[f"{ROOT}.api"]}
    assert f"{ROOT}.image.load" in api and f"{ROOT}.params" in api
    assert any(kind == "function" for edges in graph.values() for _, _, kind in edges)
    assert any(t.startswith(f"{ROOT}.") for t, _, _ in graph[ROOT])


@pytest.mark.parametrize("rule", list(GRAPH_RULES))
def test_import_rule(package, rule):
    _, graph = package
    found = GRAPH_RULES[rule](graph)
    assert not found, "\n".join(found)


def test_no_function_over_80_lines(package):
    sources, _ = package
    found = check_lengths(sources)
    assert not found, "\n".join(found)


# -- every rule catches a breach ----------------------------------------------------------

CLEAN = {
    "dotpuzzle": '_LAZY = {"api": ("trace",)}\n',
    "dotpuzzle.params": "import dataclasses\n",
    "dotpuzzle.errors": "",
    "dotpuzzle.api": "from .image.load import load\nfrom .puzzle import page\n",
    "dotpuzzle.image": "",
    "dotpuzzle.image.load": "from ..errors import E\n",
    "dotpuzzle.image.edges": "from .load import load\nfrom ..params import P\n",
    "dotpuzzle.walk": "",
    "dotpuzzle.walk.graph": "from ..params import P\n",
    "dotpuzzle.drawing": "",
    "dotpuzzle.drawing.line": "from ..walk.graph import Graph\n",
    "dotpuzzle.puzzle": "",
    "dotpuzzle.puzzle.layout": "from ..drawing.line import Line\n",
    "dotpuzzle.puzzle.page": "from .layout import Puzzle\nfrom ..errors import E\n",
    "dotpuzzle.cli": "",
    "dotpuzzle.cli.main": "def main():\n    from .. import api, __version__\n",
    "dotpuzzle.web": "",
    "dotpuzzle.web.app": "from ..cli.main import main\nfrom .. import api\n",
}


def _with(**changes):
    sources = dict(CLEAN)
    sources.update({k.replace("__", "."): v for k, v in changes.items()})
    return sources


def test_a_clean_package_has_no_breach():
    assert breaches(CLEAN) == {rule: [] for rule in [*GRAPH_RULES, "lengths"]}
    graph = imports(CLEAN)
    assert {t for t, _, _ in graph["dotpuzzle.cli.main"]} == {"dotpuzzle.api", "dotpuzzle"}
    assert graph["dotpuzzle"] == [("dotpuzzle.api", 1, "function")]


BAD = {
    # a cycle through an import inside a function, two packages apart
    "cycles": (dict(dotpuzzle__errors="def f():\n    from .puzzle.page import draw\n"),
               "import cycle: dotpuzzle.errors -> dotpuzzle.puzzle.page -> dotpuzzle.errors"),
    # the library reaching up into the command line, by an absolute import in a method
    "fronts": (dict(dotpuzzle__batch="class A:\n    def f(self):\n        import dotpuzzle.cli.main\n"),
               "dotpuzzle.batch imports dotpuzzle.cli.main (line 3 (function))"),
    # an early stage importing a later one
    "stages": (dict(dotpuzzle__image__edges="from .load import load\nfrom ..walk import graph\n"),
               "dotpuzzle.image.edges imports dotpuzzle.walk.graph (line 2 (module)): stage image"),
    # the page reaching image processing through the drawing stage
    "page": (dict(dotpuzzle__drawing__line="from ..walk.graph import G\n"
                  "def f():\n    from ..image.fdog import k\n"),
             "dotpuzzle.puzzle.page needs image processing: dotpuzzle.puzzle.page -> "
             "dotpuzzle.puzzle.layout -> dotpuzzle.drawing.line -> dotpuzzle.image"),
    "params": (dict(dotpuzzle__params="from .errors import UsageError\n"),
               "dotpuzzle.params imports dotpuzzle.errors (line 1)"),
    # 81 lines from def to end, the decorators not counted
    "lengths": (dict(dotpuzzle__walk__fleury="import functools\n@functools.cache\n@functools.wraps(f)"
                     "\ndef splice(x):\n" + "    x += 1\n" * 80),
                "dotpuzzle.walk.fleury.splice (line 4) is 81 lines long"),
}


@pytest.mark.parametrize("rule", list(BAD))
def test_each_rule_catches_its_breach(rule):
    changes, expected = BAD[rule]
    found = breaches(_with(**changes))
    assert any(b.startswith(expected) for b in found[rule]), found[rule]
    others = {r: f for r, f in found.items() if f and r != rule and not (
        rule == "cycles" and r in ("stages", "page"))}    # that cycle also breaks the layers
    assert not others, others


def test_more_breaches_are_caught():
    # a subject stage that does not exist yet sits between image and walk
    sources = _with(dotpuzzle__subject="", dotpuzzle__subject__mask="from ..walk.graph import G\n")
    assert breaches(sources)["stages"][0].startswith(
        "dotpuzzle.subject.mask imports dotpuzzle.walk.graph")
    ok = _with(dotpuzzle__subject="", dotpuzzle__subject__mask="from ..image.edges import E\n",
               dotpuzzle__walk__graph="from ..subject.mask import M\n")
    assert breaches(ok)["stages"] == []
    # a book that draws its pages from the photo, and a stage importing the orchestration
    sources = _with(dotpuzzle__puzzle__book="from ..api import trace\n")
    found = breaches(sources)
    assert any(b.startswith("dotpuzzle.puzzle.book needs image processing: dotpuzzle.puzzle.book"
                            " -> dotpuzzle.api -> dotpuzzle.image") for b in found["page"])
    assert any(b.startswith("dotpuzzle.puzzle.book imports dotpuzzle.api") for b in found["stages"])
    # the lazy table of the package naming the command line; the web page beside it is fine
    found = breaches(_with(dotpuzzle='_LAZY = {"cli.main": ("main",)}\n'))
    assert found["fronts"] == ["dotpuzzle imports dotpuzzle.cli.main (line 1 (function)): "
                               "only cli/ and web/ may"]
    # importlib.import_module with a relative name; a shared module reaching a stage
    found = breaches(_with(dotpuzzle__errors="import importlib\n"
                           "def f():\n    importlib.import_module('.image.load', __package__)\n"))
    assert found["stages"][0].startswith("dotpuzzle.errors imports dotpuzzle.image.load")
    # an import only for type checkers never runs: no cycle, but the layers still count
    found = breaches(_with(dotpuzzle__image__load="from typing import TYPE_CHECKING\n"
                           "if TYPE_CHECKING:\n    from ..api import Photo\n"))
    assert found["cycles"] == [] and found["stages"][0].startswith(
        "dotpuzzle.image.load imports dotpuzzle.api (line 3 (typing))")
    # a self-import is a cycle of one; a nested function is measured on its own
    assert breaches(_with(dotpuzzle__walk__graph="from . import graph\n"))["cycles"] == [
        "import cycle: dotpuzzle.walk.graph -> dotpuzzle.walk.graph"]
    nested = "def outer():\n    def inner():\n" + "        pass\n" * 80
    assert [f for _, f, _, _ in long_functions({"m": nested})] == ["outer", "outer.inner"]


def test_the_real_package_with_a_bad_module_added(package):
    sources, _ = package
    bad = dict(sources)
    bad[f"{ROOT}.image.bad"] = "def f():\n    from ..puzzle.page import save_pdf\n"
    bad[f"{ROOT}.puzzle.page"] = sources[f"{ROOT}.puzzle.page"] + "\nfrom ..image import bad\n"
    found = breaches(bad)
    assert any("dotpuzzle.image.bad -> dotpuzzle.puzzle.page -> dotpuzzle.image.bad" in c
               or "dotpuzzle.puzzle.page -> dotpuzzle.image.bad -> dotpuzzle.puzzle.page" in c
               for c in found["cycles"]), found["cycles"]
    assert any(b.startswith("dotpuzzle.image.bad imports dotpuzzle.puzzle.page")
               for b in found["stages"])
    assert any(b.startswith("dotpuzzle.puzzle.page needs image processing")
               for b in found["page"])


# -- the documents name the modules that are there ----------------------------------------

DOCS = PACKAGE.parent / "docs"


def documented_tree(text):
    """The module paths of docs/architecture.md's tree ("dotpuzzle/image/load.py", ...)."""
    block = text.split("## The tree", 1)[1].split("```", 2)[1]
    paths, stack = [], []
    for line in block.splitlines():
        name = line.strip().split(" ", 1)[0]
        if not name:
            continue
        depth = (len(line) - len(line.lstrip(" "))) // 2
        stack[depth:] = [name]
        if name.endswith(".py"):
            paths.append("".join(stack))
    return paths


def _tracked_modules():
    """The package's modules in git (all of them outside a git checkout)."""
    import subprocess
    here = sorted(str(f.relative_to(PACKAGE.parent)) for f in PACKAGE.rglob("*.py"))
    try:
        out = subprocess.run(["git", "ls-files", ROOT], cwd=PACKAGE.parent, capture_output=True,
                             text=True, check=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        return here
    return [f for f in here if f in out] if out else here


def test_architecture_md_lists_every_module():
    text = (DOCS / "architecture.md").read_text()
    listed = documented_tree(text)
    assert f"{ROOT}/image/load.py" in listed and f"{ROOT}/api.py" in listed
    missing = [f for f in _tracked_modules()
               if f not in listed and not (f.endswith("__init__.py") and f != f"{ROOT}/__init__.py")]
    gone = [f for f in listed if not (PACKAGE.parent / f).exists()]
    assert not missing and not gone, f"not in docs/architecture.md: {missing}; no such module: {gone}"


@pytest.mark.parametrize("doc", ["README.md", "docs/api.md", "docs/architecture.md"])
def test_documents_name_modules_that_exist(doc):
    import re
    text = (PACKAGE.parent / doc).read_text()
    named = set(re.findall(rf"`({ROOT}(?:\.\w+)+)", text))
    assert named or doc == "README.md"
    sources = read_package()
    gone = sorted(n for n in named if n not in sources and not _defines(sources, *n.rsplit(".", 1)))
    assert not gone, f"{doc} names what is not there: {gone}"


def _defines(sources, module, name):
    """Whether ``module`` defines ``name`` at its top, or names it in a string (``__all__``)."""
    if module not in sources:
        return False
    tree = ast.parse(sources[module])
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and node.value == name:
            return True
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and node.name == name:
            return True
        if isinstance(node, (ast.Assign, ast.AnnAssign, ast.ImportFrom)):
            targets = node.targets if isinstance(node, ast.Assign) else \
                [node.target] if isinstance(node, ast.AnnAssign) else []
            names = {getattr(t, "id", None) for t in targets} | \
                {a.asname or a.name for a in getattr(node, "names", [])}
            if name in names:
                return True
    return False


def test_readme_layout_names_modules_that_exist():
    import re
    text = (PACKAGE.parent / "README.md").read_text()
    layout = text.split("## Layout", 1)[1].split("\n## ", 1)[0]
    groups = re.findall(r"`(\w+)/`\s+\(([^)]*)\)", layout)
    assert len(groups) >= 4, "README's Layout names each stage folder with its modules"
    gone = [f"{folder}/{m}.py" for folder, names in groups for m in re.findall(r"`(\w+)`", names)
            if not (PACKAGE / folder / f"{m}.py").exists()]
    assert not gone, f"README's Layout names what is not there: {gone}"
