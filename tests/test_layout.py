"""The package's folders are its architecture: the README's Layout table is the folder listing,
the package root holds no module of a job, and no module reads another's private attributes."""

import ast
import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[1]
TOP_LEVEL = ("strategies", "behaviors", "envs")


def layout_rows() -> dict[str, set[str]]:
    """The README's Layout table: folder -> the modules its row names."""
    text = (ROOT / "README.md").read_text()
    table = text[text.index("## Layout") :].split("\n\n")[2]
    rows = {}
    for line in table.splitlines()[2:]:
        folder, _, modules = (cell.strip() for cell in line.strip("|").split("|", 2))
        rows[folder.strip("`")] = set(re.findall(r"`(\w+\.py)`", modules))
    return rows


def packages() -> dict[str, set[str]]:
    folders = [p for p in (ROOT / "evoes").iterdir() if (p / "__init__.py").exists()] + [
        ROOT / name for name in TOP_LEVEL
    ]
    return {f"{p.relative_to(ROOT)}/": {m.name for m in p.glob("*.py") if m.name != "__init__.py"} for p in folders}


def test_the_readme_layout_table_is_the_folder_listing():
    rows, found = layout_rows(), packages()
    assert set(rows) == set(found)
    for folder, modules in found.items():
        assert modules <= rows[folder], f"{folder}: {sorted(modules - rows[folder])} are not in the README's Layout row"
        assert rows[folder] <= modules, (
            f"{folder}: the README names {sorted(rows[folder] - modules)}, which are not there"
        )


def test_the_package_root_holds_only_the_entry_points():
    assert {p.name for p in (ROOT / "evoes").glob("*.py")} == {"__init__.py", "__main__.py", "version.py"}


def sources():
    for folder in ("evoes", *TOP_LEVEL):
        yield from (ROOT / folder).rglob("*.py")


def private_names(tree: ast.AST) -> set[str]:
    """The private attributes and methods a module defines (``self._x = ...``, ``def _x``)."""
    names = set()
    for node in ast.walk(tree):
        if (
            isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and node.name.startswith("_")
            and not node.name.startswith("__")
        ):
            names.add(node.name)
        elif (
            isinstance(node, ast.Attribute)
            and isinstance(node.ctx, ast.Store)
            and node.attr.startswith("_")
            and not node.attr.startswith("__")
        ):
            names.add(node.attr)
    return names


def test_no_module_reads_another_modules_private_attributes():
    trees = {path: ast.parse(path.read_text()) for path in sources()}
    defined = {path: private_names(tree) for path, tree in trees.items()}
    reached = []
    for path, tree in trees.items():
        others = set().union(*(names for other, names in defined.items() if other != path)) - defined[path]
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and node.attr in others and not node.attr.startswith("__"):
                owner = node.value
                if isinstance(owner, ast.Name) and owner.id in ("self", "cls"):
                    continue
                reached.append(f"{path.relative_to(ROOT)}:{node.lineno} .{node.attr}")
    assert not reached, reached
