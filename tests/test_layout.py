"""The package's shape: imports run one way, and no module uses another's private names.

The layout (docs/design.md) is: the IR (``compiler/ir``) imports nothing of
symbio but the errors; what backends consume (``compiler/mdp``) imports the
IR; the front ends (``compiler/ddc``, ``compiler/rddl``) import the IR (and
the mdp layer: DDC evaluates its root state with it, RDDL simplifies
preconditions with it), never a backend
or each other; backends import mdp and the IR, never a front end; nothing
imports the CLI. These tests read the source with ``ast``, so they hold for
every module, imported at run time or not.
"""

from __future__ import annotations

import ast
import os

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NOT_PACKAGE = {"tests", "benchmarks", "docs", "build", "dist", ".venv", ".git"}


def package_modules() -> dict[str, str]:
    """Module name (``compiler.ir.model``, relative to ``symbio``) -> file, for every package module."""
    out = {}
    for root, dirs, files in os.walk(REPO):
        rel = os.path.relpath(root, REPO)
        dirs[:] = [d for d in dirs if not (rel == "." and d in NOT_PACKAGE) and not d.startswith((".", "__"))
                   and not d.endswith(".egg-info") and os.path.exists(os.path.join(root, d, "__init__.py"))]
        for f in files:
            if f.endswith(".py"):
                parts = [] if rel == "." else rel.split(os.sep)
                name = f[:-3]
                mod = ".".join(parts + ([] if name == "__init__" else [name]))
                out[mod] = os.path.join(root, f)
    return out


MODULES = package_modules()


def _package_of(mod: str, path: str) -> str:
    return mod if path.endswith("__init__.py") else mod.rpartition(".")[0]


def imports(mod: str) -> list[tuple[str, list[str], int]]:
    """(imported symbio module, names imported from it, line) of every import in ``mod``."""
    path = MODULES[mod]
    tree = ast.parse(open(path, encoding="utf-8").read(), path)
    pkg = _package_of(mod, path)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".") if pkg else []
                base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
                target = ".".join(base + ([node.module] if node.module else []))
            elif node.module and (node.module == "symbio" or node.module.startswith("symbio.")):
                target = node.module[len("symbio."):] if node.module != "symbio" else ""
            else:
                target = None
            names = [a.name for a in node.names]
            if target is not None:
                # "from . import x" imports the module x when there is one
                subs = [f"{target}.{n}" if target else n for n in names]
                if all(s in MODULES for s in subs):
                    out += [(s, [], node.lineno) for s in subs]
                else:
                    out.append((target, names, node.lineno))
            else:
                out.append(("<external>:" + (node.module or ""), names, node.lineno))
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("symbio."):
                    out.append((a.name[len("symbio."):], [], node.lineno))
                else:
                    out.append(("<external>:" + a.name, [], node.lineno))
    return out


def layer(mod: str) -> str:
    for prefix, name in (("compiler.ir", "ir"), ("compiler.mdp", "mdp"), ("compiler.ddc", "ddc"),
                         ("compiler.rddl", "rddl"), ("compiler.lint", "lint"), ("backends", "backends"),
                         ("runtime", "runtime")):
        if mod == prefix or mod.startswith(prefix + "."):
            return name
    return mod or "symbio"


# what each layer may import, besides itself; `files` (bounded input reads) and `memory` (what an
# allocation may take) are foundations like `errors`, importing nothing of symbio but it and `interrupts`
ALLOWED = {
    "ir": {"errors"},
    "mdp": {"ir", "errors"},
    "ddc": {"ir", "mdp", "errors", "files", "options", "compiler.timers", "compiler.frontends"},
    "rddl": {"ir", "mdp", "errors", "files", "options", "compiler.timers", "compiler.frontends"},
    "backends": {"ir", "mdp", "errors", "memory", "options"},
    # symbio check: evaluates the compiled model; DDC's observation files for an unread observation
    "lint": {"ir", "mdp", "ddc", "errors", "files", "compiler", "compiler.frontends"},
    # sessions sit on top: any front end (DDC's sensors), the compiler, the backends; never the CLI
    "runtime": {"ir", "mdp", "ddc", "rddl", "backends", "errors", "files", "options", "compiler",
                "compiler.frontends", "compiler.timers"},
}


def test_the_layout_has_the_packages_of_the_design():
    for pkg in ("compiler", "compiler.ir", "compiler.mdp", "compiler.ddc", "compiler.ddc.prolog", "compiler.rddl",
                "backends", "backends.hype_mc", "backends.value_iteration"):
        assert pkg in MODULES, pkg
    flat = [m for m in MODULES if m.startswith("compiler.") and m.count(".") == 1
            and m.split(".")[1].startswith(("ddc_", "rddl_", "prolog_"))]
    assert flat == [], "prefixed modules belong in their package"


@pytest.mark.parametrize("mod", sorted(m for m in MODULES if layer(m) in ALLOWED))
def test_imports_run_one_way(mod):
    own = layer(mod)
    bad = []
    for target, _, line in imports(mod):
        if target.startswith("<external>") or layer(target) == own:
            continue
        if layer(target) not in ALLOWED[own] and target not in ALLOWED[own]:
            bad.append(f"{MODULES[mod]}:{line}: {own} imports {target}")
    assert not bad, "\n".join(bad)


def test_nothing_imports_the_cli():
    users = [f"{MODULES[m]}:{line}" for m in MODULES for t, _, line in imports(m) if t == "cli"]
    assert users == []


# underscore names that are documented public API of the standard library
DOCUMENTED = {"os._exit", "_thread", "sys._getframe", "sys._current_frames"}  # documented APIs with a leading _


def test_no_module_imports_a_private_name_of_another():
    bad = []
    for mod in MODULES:
        for target, names, line in imports(mod):
            module_path = target.split(":", 1)[-1]
            if module_path not in DOCUMENTED and any(part.startswith("_") and part != "__future__"
                                                     for part in module_path.split(".") if part):
                bad.append(f"{MODULES[mod]}:{line}: imports the private module {module_path}")
            for n in names:
                if n.startswith("_") and not n.startswith("__"):
                    bad.append(f"{MODULES[mod]}:{line}: imports {n} from {module_path or 'symbio'}")
    assert not bad, "\n".join(bad)


def test_no_module_reads_a_private_attribute_of_an_imported_module():
    bad = []
    for mod, path in MODULES.items():
        tree = ast.parse(open(path, encoding="utf-8").read(), path)
        aliases = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                aliases |= {(a.asname or a.name).split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                for a in node.names:
                    full = f"{node.module}.{a.name}" if node.module else a.name
                    if node.level and (_package_of(mod, path) + "." + full).lstrip(".") in MODULES:
                        aliases.add(a.asname or a.name)
                    elif full.startswith("symbio.") and full[len("symbio."):] in MODULES:
                        aliases.add(a.asname or a.name)
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
                    and isinstance(node.value, ast.Name) and node.value.id in aliases
                    and f"{node.value.id}.{node.attr}" not in DOCUMENTED):
                bad.append(f"{path}:{node.lineno}: {node.value.id}.{node.attr}")
    assert not bad, "\n".join(bad)
