"""The workspace's modules import each other without cycles, and only by public names.

Read with ``ast`` from every module of ``src/<pkg>/<pkg>/`` (function-level imports
included: a cycle there is still a cycle a reader must hold in mind). A name imported
from another module of the workspace must be public: no leading underscore, and in the
module's ``__all__`` when it has one (the name's home says it is meant to be used
from outside). Attribute access through an imported module (``bag._x``) counts too.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass, field
from pathlib import Path

from install_util import SRC


@dataclass
class Module:
    name: str
    path: Path
    tree: ast.Module
    exported: set[str] | None  # __all__, None when the module has none
    imports: set[str] = field(default_factory=set)  # workspace modules imported


def _modules() -> dict[str, Module]:
    out: dict[str, Module] = {}
    for pkg in sorted(p for p in SRC.iterdir() if (p / p.name).is_dir()):
        for path in sorted((pkg / pkg.name).rglob("*.py")):
            parts = list(path.relative_to(pkg).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            tree = ast.parse(path.read_text(), str(path))
            out[".".join(parts)] = Module(".".join(parts), path, tree, _exported(tree))
    return out


def _exported(tree: ast.Module) -> set[str] | None:
    for node in tree.body:
        target = node.targets[0] if isinstance(node, ast.Assign) else None
        if isinstance(node, ast.AnnAssign):
            target = node.target
        if isinstance(target, ast.Name) and target.id == "__all__":
            assert isinstance(node.value, (ast.List, ast.Tuple))
            return {e.value for e in node.value.elts if isinstance(e, ast.Constant)}
    return None


def _package_of(m: Module) -> str:
    return m.name if m.path.name == "__init__.py" else m.name.rpartition(".")[0]


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _scan(mods: dict[str, Module]) -> list[str]:
    """Fill each module's imports; the offending uses of names, as text."""
    bad: list[str] = []
    for m in mods.values():
        aliases: dict[str, str] = {}  # local name -> workspace module it is bound to
        for node in ast.walk(m.tree):
            where = f"{m.path.relative_to(SRC)}:{getattr(node, 'lineno', 0)}"
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name in mods and a.name != m.name:
                        m.imports.add(a.name)
                        if a.asname:
                            aliases[a.asname] = a.name
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = _package_of(m).split(".")[
                        : len(_package_of(m).split(".")) - node.level + 1
                    ]
                    base = ".".join([*up, base] if base else up)
                for a in node.names:
                    sub = f"{base}.{a.name}"
                    if sub in mods:  # a module of a package
                        m.imports.add(sub)
                        aliases[a.asname or a.name] = sub
                    elif base in mods and base != m.name:
                        m.imports.add(base)
                        target = mods[base]
                        if _private(a.name):
                            bad.append(f"{where}: private {base}.{a.name}")
                        elif target.exported is not None and a.name not in target.exported:
                            bad.append(f"{where}: {base}.{a.name} is not in its __all__")
        for node in ast.walk(m.tree):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id in aliases
                and _private(node.attr)
            ):
                where = f"{m.path.relative_to(SRC)}:{node.lineno}"
                bad.append(f"{where}: private {aliases[node.value.id]}.{node.attr}")
    return bad


def _cycles(mods: dict[str, Module]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0
    for root in mods:
        if root in index:
            continue
        work = [(root, iter(sorted(mods[root].imports)))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            w = next(children, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(mods[w].imports))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    x = stack.pop()
                    on_stack.discard(x)
                    comp.append(x)
                    if x == v:
                        break
                if len(comp) > 1:
                    found.append(sorted(comp))
    return found


def test_no_module_imports_another_by_a_private_or_unexported_name() -> None:
    bad = _scan(_modules())
    assert not bad, "\n".join(bad)


def test_no_module_import_cycle() -> None:
    mods = _modules()
    _scan(mods)
    assert len(mods) > 100 and sum(len(m.imports) for m in mods.values()) > 300  # it reads
    cycles = _cycles(mods)
    assert not cycles, "\n".join(" <-> ".join(c) for c in cycles)


def test_the_scan_sees_a_cycle_and_a_private_import(tmp_path: Path) -> None:
    """The checks can fail: a cycle and a private import, made up, are found."""
    a = ast.parse("from pkg.b import _helper\n")
    b = ast.parse("import pkg.a\nfrom pkg.a import public\n")
    mods = {
        "pkg.a": Module("pkg.a", SRC / "pkg/pkg/a.py", a, {"public"}),
        "pkg.b": Module("pkg.b", SRC / "pkg/pkg/b.py", b, {"other"}),
    }
    bad = _scan(mods)
    assert any("private pkg.b._helper" in x for x in bad), bad
    assert _cycles(mods) == [["pkg.a", "pkg.b"]]
    assert not any("pkg.a.public" in x for x in bad)


def test_the_architecture_page_names_only_modules_that_exist() -> None:
    """docs/architecture.md's dotted module names (``elhs_x.y``) are modules here."""
    import re

    text = (SRC.parent / "docs" / "architecture.md").read_text()
    mods = _modules()
    named = set(re.findall(r"`(elhs_[a-z_]+\.[a-z_.]+)`", text))
    assert len(named) > 20
    missing = sorted(n for n in named if n not in mods)
    assert not missing, missing
