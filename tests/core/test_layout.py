"""The core's parts import one way: physics <- control, acoustics <- inversion <- analysis, io.

Every import of every module of ``packages/vocaltract/vocaltract`` (module level or inside a
function) is read from its source with ``ast``; a module of a part may import its own part,
a lower one, or the infrastructure (the top-level modules), never a higher part.
"""

import ast
from pathlib import Path

import pytest

import vocaltract

PACKAGE = Path(vocaltract.__file__).resolve().parent
#: Rank of each part; a module may import parts of lower or equal rank.
RANK = {"physics": 0, "control": 1, "acoustics": 1, "inversion": 2, "analysis": 3, "io": 3}
#: Top-level modules every part may use; they import no part (but ``cli``, the command,
#: and ``model``, the import path of earlier versions).
INFRASTRUCTURE = {"errors", "paths", "cluster", "figures", "numba_cache"}


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        if len(rel.parts) > 1 and rel.parts[0].startswith("_"):   # _config, _data: data
            continue
        yield rel, path


def _imports(rel, path):
    """Dotted names of the vocaltract modules and packages that ``path`` imports."""
    package = ["vocaltract", *rel.parts[:-1]]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "vocaltract"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] == "vocaltract":
                out.add(target)
                out |= {f"{target}.{a.name}" for a in node.names}
    return out


def _part(name):
    parts = name.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in RANK else None


def test_every_module_is_in_a_part_or_the_infrastructure():
    top = {rel.stem for rel, _ in _modules() if len(rel.parts) == 1}
    assert top <= INFRASTRUCTURE | {"__init__", "cli", "model"}, top - INFRASTRUCTURE
    assert "__init__" in top
    assert {rel.parts[0] for rel, _ in _modules() if len(rel.parts) > 1} == set(RANK)


def _module_exists(name):
    """Whether the dotted vocaltract name is a module or package of the source tree, or a
    name defined at the top level of one (``from vocaltract.x import f`` adds ``...x.f``)."""
    rel = Path(*name.split(".")[1:])
    if (PACKAGE / rel).with_suffix(".py").is_file() or (PACKAGE / rel / "__init__.py").is_file():
        return True
    parent = (PACKAGE / rel.parent).with_suffix(".py")
    if not parent.is_file():
        parent = PACKAGE / rel.parent / "__init__.py"
    return parent.is_file() and rel.name in _top_level_names(parent)


def _top_level_names(path):
    tree = ast.parse(path.read_text(), str(path))
    names = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names |= {t.id for t in targets if isinstance(t, ast.Name)}
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
    return names


def _literal(path, name):
    """The value of the top-level assignment ``name = <literal>`` in ``path``."""
    for node in ast.parse(path.read_text(), str(path)).body:
        targets = (node.targets if isinstance(node, ast.Assign)
                   else [node.target] if isinstance(node, ast.AnnAssign) else [])
        if any(isinstance(t, ast.Name) and t.id == name for t in targets):
            return ast.literal_eval(node.value)
    raise AssertionError(f"{path} assigns no {name}")


@pytest.mark.parametrize("rel, path", list(_modules()), ids=lambda v: str(v))
def test_imports_run_one_way(rel, path):
    imported = _imports(rel, path)
    if len(rel.parts) == 1:
        if rel.stem == "__init__":
            # the package's root imports none of its modules but numba_cache (standard
            # library only; it must point numba's cache before any kernel is defined):
            # ``import vocaltract`` is cheap and cannot form a cycle with any part
            assert imported <= {"vocaltract", "vocaltract.numba_cache"}, imported
            assert not _imports(Path("numba_cache.py"), PACKAGE / "numba_cache.py")
        elif rel.stem == "model":
            # the old import path re-exports the physics part's model, nothing higher
            assert imported and {_part(n) for n in imported} == {"physics"}, imported
        elif rel.stem == "cli":
            # the command sits above every part: it may import any, but only names that
            # exist, and each subcommand module it registers by name defines register()
            missing = sorted(n for n in imported if not _module_exists(n))
            assert not missing, missing
            for module in _literal(path, "SUBCOMMAND_MODULES"):
                target = PACKAGE / Path(*module.split("."))
                target = (target / "__init__.py" if target.is_dir()
                          else target.with_suffix(".py"))
                assert "register" in _top_level_names(target), module
        else:
            assert rel.stem in INFRASTRUCTURE, rel
            assert not {n for n in imported if _part(n)}, rel
        return
    own = RANK[rel.parts[0]]
    upward = sorted(n for n in _imports(rel, path)
                    if _part(n) is not None and RANK[_part(n)] > own)
    assert not upward, f"{rel} ({rel.parts[0]}) imports higher parts: {upward}"


def test_the_check_sees_an_upward_import(tmp_path):
    """The scan itself: a physics module importing the inversion part is caught."""
    bad = tmp_path / "geometry.py"
    bad.write_text("def f():\n    from ..inversion.fit import Fitter\n")
    names = _imports(Path("physics") / "geometry.py", bad)
    assert "vocaltract.inversion.fit" in names
    assert RANK[_part("vocaltract.inversion.fit")] > RANK["physics"]


def test_the_check_sees_a_name_the_command_cannot_import(tmp_path):
    """The scan of ``cli``: an import of a module that does not exist is caught."""
    bad = tmp_path / "cli.py"
    bad.write_text("def f():\n    from vocaltract.inversion.no_such_module import g\n")
    names = _imports(Path("cli.py"), bad)
    assert "vocaltract.inversion.no_such_module" in names
    assert not _module_exists("vocaltract.inversion.no_such_module")
    assert _module_exists("vocaltract.inversion.fit") and _module_exists("vocaltract.cli.main")
