"""A griffe extension that reads the evoes package as Python imports it, for the API reference.

Two things a static reading of ``evoes/`` misses: the sub-packages that ``setup.cfg``'s
``package_dir`` installs from the top level (``strategies/`` as ``evoes.strategies``, ...), and the
public names of ``evoes/__init__.py``'s lazy table, ``_EXPORTS`` (``import evoes`` imports each on
first use, PEP 562, so the source has no ``evoes.Trainer``). This loads the first under ``evoes``
and adds each name of the second as an alias of the object its module defines, so the API pages
say ``::: evoes.Trainer`` and keep saying it wherever the table says the class lives.

A strategy's hyperparameters are class attributes declared as ``Hyperparameter(default, type,
check, doc="...")``; each is shown as ``name: type = default`` with its ``doc`` as its docstring.
"""

import ast
import sys
from pathlib import Path

import griffe

sys.path.insert(0, str(Path(__file__).parent))
from package_names import exports, package_dirs  # noqa: E402


def declaration(node) -> tuple[str, str | None, str | None] | None:
    """(doc, default, type) of an attribute assigned a call with a string ``doc=`` keyword, as
    source text: ``Hyperparameter(default, type, ..., doc="...")`` gives all three, a run setting's
    ``setting(default, check, ..., doc="...")`` its doc and default (its type is the field's own
    annotation); None for any other attribute."""
    value = getattr(node, "value", None)
    if not isinstance(value, ast.Call):
        return None
    for keyword in value.keywords:
        if keyword.arg == "doc" and isinstance(keyword.value, ast.Constant) and isinstance(keyword.value.value, str):
            default = ast.unparse(value.args[0]) if value.args else None
            hyperparameter = isinstance(value.func, ast.Name) and value.func.id == "Hyperparameter"
            kind = ast.unparse(value.args[1]) if hyperparameter and len(value.args) >= 2 else None
            return keyword.value.value, default, kind
    return None


class LazyExports(griffe.Extension):
    """Mounts the ``package_dir`` sub-packages under ``evoes``, adds ``evoes.NAME`` for every lazy name,
    and documents each declared hyperparameter with its ``doc``."""

    def on_attribute_instance(self, *, node, attr: griffe.Attribute, **kwargs) -> None:
        declared = declaration(node)
        if declared is None:
            return
        doc, default, kind = declared
        if attr.docstring is None:
            attr.docstring = griffe.Docstring(doc, parent=attr)
        if default is not None:
            attr.value = default
        if kind is not None:
            attr.annotation = kind

    def on_package(self, *, pkg: griffe.Module, loader: griffe.GriffeLoader, **kwargs) -> None:
        if pkg.name != "evoes":
            return
        root = Path(pkg.filepath).parent.parent
        for child, folder in package_dirs(root / "setup.cfg", "evoes").items():
            if child not in pkg.members:
                sub = griffe.GriffeLoader(
                    extensions=loader.extensions,
                    search_paths=[folder.parent],
                    docstring_parser=loader.docstring_parser,
                    docstring_options=loader.docstring_options,
                    lines_collection=loader.lines_collection,
                    modules_collection=loader.modules_collection,
                ).load(folder.name)
                loader.modules_collection.del_member(folder.name)
                sub.name = child
                pkg.set_member(child, sub)
        table = exports(Path(pkg.filepath).read_text())
        # Resolve every target before adding any alias: `expectation` and `trajectory` are both a
        # submodule and the function it defines, and the alias takes the submodule's name.
        targets = {name: pkg[f"{module.removeprefix('evoes.')}.{name}"] for name, module in table.items()}
        for name, target in targets.items():
            pkg.set_member(name, griffe.Alias(name, target, parent=pkg))
