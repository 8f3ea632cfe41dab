"""The documentation site: every public name has an API entry, the figures it shows are committed,
its Python examples run as pasted, and the built site (``mkdocs build --strict``) has no broken
internal link or image. The build needs the ``docs`` extra and is skipped without it."""

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
sys.path.insert(0, str(DOCS / "scripts"))

from check_links import broken_links  # noqa: E402
from package_names import exports, package_dirs  # noqa: E402

PYTHON_BLOCK = re.compile(r"```python\n(.*?)```", re.S)
IMAGE = re.compile(r"!\[[^\]]*\]\(([^)]+)\)")


def pages() -> list[Path]:
    return sorted(path for path in DOCS.rglob("*.md") if "scripts" not in path.parts)


def test_every_public_name_of_evoes_has_an_api_entry():
    table = exports((ROOT / "evoes" / "__init__.py").read_text())
    assert "Trainer" in table and "MaxEnt" in table
    entries = set(re.findall(r"^::: (\S+)", "".join(p.read_text() for p in (DOCS / "api").glob("*.md")), re.M))
    missing = sorted(name for name in table if f"evoes.{name}" not in entries)
    assert not missing, f"public names with no `::: evoes.NAME` under docs/api/: {missing}"


def test_the_package_dir_sub_packages_are_found_for_the_api_reference():
    found = package_dirs(ROOT / "setup.cfg", "evoes")
    assert {"strategies", "behaviors", "envs"} <= set(found)
    assert all((folder / "__init__.py").is_file() for folder in found.values())


def test_every_figure_the_pages_and_results_show_is_served_by_the_site():
    """The site's hook serves each figure under results/ that a page or RESULTS.md shows, at any depth
    (a figure two folders down was once linked and missing from the site)."""
    sys.path.insert(0, str(DOCS / "scripts"))
    try:
        from results_figures import results_files
    finally:
        sys.path.pop(0)
    served = {path.relative_to(ROOT / "results").as_posix() for path in results_files()}
    results_page = ROOT / "results" / "RESULTS.md"
    shown = [
        src.split("results/", 1)[1] for page in pages() for src in IMAGE.findall(page.read_text()) if "results/" in src
    ]
    shown += [src for src in IMAGE.findall(results_page.read_text()) if "://" not in src]
    assert any(src.count("/") >= 2 for src in shown)
    assert not [src for src in shown if src not in served], "figures the site would not serve"


def test_every_figure_the_pages_show_is_committed_under_results():
    shown = [(page, src) for page in pages() for src in IMAGE.findall(page.read_text())]
    assert len(shown) >= 10
    for page, src in shown:
        assert src.startswith(("results/", "../results/")), (
            f"{page.name} shows {src}, not a committed figure under results/"
        )
        assert (ROOT / "results" / src.split("results/", 1)[1]).is_file(), (
            f"{page.name} shows {src}, which does not exist"
        )


def test_the_link_checker_reports_missing_files_anchors_and_links_outside(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "index.html").write_text(
        '<a id="top" href="sub/page.html#here">ok</a><img src="missing.png"><a href="#nowhere">x</a>'
        '<a href="../outside.html">y</a><a href="https://example.org/">external</a><a href="/sub/page.html">root</a>'
    )
    (tmp_path / "sub" / "page.html").write_text('<h2 id="here">here</h2><a href="../index.html#top">back</a>')
    broken, checked = broken_links(tmp_path)
    assert checked == 6
    assert len(broken) == 3, broken
    assert any("missing.png" in line for line in broken)
    assert any("no id 'nowhere'" in line for line in broken)
    assert any("outside the site" in line for line in broken)


def readme_examples() -> set[str]:
    return set(PYTHON_BLOCK.findall((ROOT / "README.md").read_text()))


def doc_examples() -> list[tuple[str, str]]:
    """The pages' Python examples that the README does not hold (tests/test_readme.py runs those)."""
    known = readme_examples()
    return [
        (f"{page.relative_to(DOCS)}#{i}", code)
        for page in pages()
        for i, code in enumerate(PYTHON_BLOCK.findall(page.read_text()))
        if code not in known
    ]


def test_the_pages_have_examples_of_their_own():
    assert len(doc_examples()) >= 5


@pytest.mark.parametrize("name, code", doc_examples(), ids=[name for name, _ in doc_examples()])
def test_example_runs_as_pasted(tmp_path, name, code):
    done = subprocess.run(
        [sys.executable, "-"],
        input=code,
        text=True,
        capture_output=True,
        cwd=tmp_path,
        timeout=240,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    assert done.returncode == 0, f"docs example {name} failed:\n{code}\n--- stderr ---\n{done.stderr[-4000:]}"
    left = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.iterdir() if p.name != "runs")
    assert not left, f"docs example {name} wrote {left} where it was pasted; examples write into runs/"


@pytest.mark.skipif(
    importlib.util.find_spec("mkdocs") is None or importlib.util.find_spec("mkdocstrings") is None,
    reason="the docs extra is not installed (pip install -e '.[docs]', or make docs)",
)
def test_the_site_builds_strictly_with_every_link_and_image_resolved(tmp_path):
    site = tmp_path / "site"
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
        cwd=ROOT,
        text=True,
        capture_output=True,
        timeout=300,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    assert done.returncode == 0, f"mkdocs build --strict failed:\n{done.stderr[-4000:]}"
    broken, checked = broken_links(site)
    assert not broken, "\n".join(broken)
    assert checked > 500
    strategies = (site / "api" / "strategies.html").read_text()
    assert "evoes.MaxEnt" in strategies and "s width on the normalised BCs" in strategies
    assert (site / "results" / "RESULTS.html").is_file() and (site / "results" / "cheetah" / "heatmaps.png").is_file()
    assert not (site / "scripts").exists()


def test_a_list_right_after_a_paragraph_line_gets_the_blank_line_python_markdown_needs():
    pytest.importorskip("mkdocs", reason="the docs extra (pip install -e '.[docs]') is not installed")
    from results_figures import lists_after_paragraphs

    assert lists_after_paragraphs("How:\n- a\n  more\n- b\n") == "How:\n\n- a\n  more\n- b\n"
    assert lists_after_paragraphs("text\n\n- a\n") == "text\n\n- a\n"
    assert lists_after_paragraphs("```\nx:\n- y\n```\n") == "```\nx:\n- y\n```\n"
