"""A MkDocs hook: the committed results (results/RESULTS.md and each experiment's figures) join the site.

MkDocs builds only what lies in ``docs_dir``; the results live in ``results/`` beside their run
folders (86 MB, nearly all histories and checkpoints). This adds, at build time, the one page and
the figures that page and the experiments page show (every ``results/**/*.png``, about 7 MB) as files of
the build, read where they are: nothing is copied into ``docs/``, and the site gets only them.

RESULTS.md is written for GitHub, which starts a list right after a paragraph's last line; Python
Markdown needs a blank line there, which ``on_page_markdown`` adds (outside code fences).
"""

from pathlib import Path

RESULTS = Path(__file__).resolve().parents[2] / "results"


def results_files() -> list[Path]:
    """The results page and the experiments' figures, as the site serves them under ``results/``."""
    return [RESULTS / "RESULTS.md", *sorted(RESULTS.glob("**/*.png"))]


def lists_after_paragraphs(markdown: str) -> str:
    """``markdown`` with a blank line before each ``-`` or ``*`` list that follows a paragraph line directly."""
    lines, fenced, previous = [], False, ""
    for line in markdown.splitlines():
        if line.lstrip().startswith("```"):
            fenced = not fenced
        starts_list = line.startswith(("- ", "* "))
        in_list = previous.startswith(("- ", "* ", " "))
        if not fenced and starts_list and previous.strip() and not in_list and not previous.startswith(("|", "#")):
            lines.append("")
        lines.append(line)
        previous = line
    return "\n".join(lines) + "\n"


def on_page_markdown(markdown, page, config, files):
    return lists_after_paragraphs(markdown) if page.file.src_uri == "results/RESULTS.md" else markdown


def on_files(files, config):
    from mkdocs.structure.files import File

    for path in results_files():
        files.append(File.generated(config, f"results/{path.relative_to(RESULTS).as_posix()}", abs_src_path=str(path)))
    return files
