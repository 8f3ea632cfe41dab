"""A MkDocs hook: the committed results (results/RESULTS.md and each experiment's figures) join the site.

MkDocs builds only what lies in ``docs_dir``; the results live in ``results/`` beside their run
folders (86 MB, nearly all histories and checkpoints). This adds, at build time, the one page and
the figures that page and the experiments page show (``results/*/*.png``, about 4 MB) as files of
the build, read where they are: nothing is copied into ``docs/``, and the site gets only them.
"""

from pathlib import Path

from mkdocs.structure.files import File

RESULTS = Path(__file__).resolve().parents[2] / "results"


def results_files() -> list[Path]:
    """The results page and the experiments' figures, as the site serves them under ``results/``."""
    return [RESULTS / "RESULTS.md", *sorted(RESULTS.glob("*/*.png"))]


def on_files(files, config):
    for path in results_files():
        files.append(File.generated(config, f"results/{path.relative_to(RESULTS).as_posix()}", abs_src_path=str(path)))
    return files
