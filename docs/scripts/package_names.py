"""What the API reference documents, read without importing evoes or griffe (so the tests read it
without the docs extra): the lazy public names of ``evoes/__init__.py`` and the ``package_dir``
sub-packages of ``setup.cfg``."""

import ast
import configparser
from pathlib import Path


def exports(source: str) -> dict[str, str]:
    """The ``_EXPORTS`` table (public name -> defining module) of a package's ``__init__.py`` source."""
    for node in ast.parse(source).body:
        targets = (
            node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(node, ast.AnnAssign) else []
        )
        if any(isinstance(target, ast.Name) and target.id == "_EXPORTS" for target in targets):
            return ast.literal_eval(node.value)
    raise ValueError("evoes/__init__.py has no _EXPORTS table")


def package_dirs(setup_cfg: Path, package: str) -> dict[str, Path]:
    """``package``'s sub-packages that ``setup_cfg``'s ``package_dir`` maps to other folders: name -> folder."""
    config = configparser.ConfigParser()
    config.read(setup_cfg)
    mapping = config.get("options", "package_dir", fallback="")
    found = {}
    for line in mapping.splitlines():
        name, _, folder = (part.strip() for part in line.partition("="))
        parent, _, child = name.rpartition(".")
        if parent == package and child and folder:
            found[child] = setup_cfg.parent / folder
    return found
