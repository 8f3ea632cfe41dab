# The documentation site: `make docs` builds it into site/ with warnings as errors.
site_name: evoes
site_description: Evolvability ES on Gymnasium environments
repo_name: evoes
docs_dir: docs
site_dir: site
strict: true
# Plain .html links, so the built site also reads from the file system (file:///.../site/index.html).
use_directory_urls: false
exclude_docs: |
  scripts/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

hooks:
  - docs/scripts/results_figures.py

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_labels: false
            inherited_members: false
            filters: ["!^_"]
            members_order: source
            merge_init_into_class: true
            extensions:
              - docs/scripts/lazy_exports.py:LazyExports

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts:
      - The nested expectation: concepts/expectation.md
      - Strategies: concepts/strategies.md
      - Engines and backends: concepts/engines-backends.md
  - How-to:
      - Your own env: how-to/own-env.md
      - Your own behaviour: how-to/own-behaviour.md
      - Your own strategy: how-to/own-strategy.md
      - Ask/tell with your own simulator: how-to/ask-tell.md
      - A Ray cluster: how-to/ray-cluster.md
      - Resuming a run: how-to/resume.md
  - The paper's experiments:
      - Overview: experiments.md
      - All results: results/RESULTS.md
  - API reference:
      - Overview: api/index.md
      - Trainer and runs: api/trainer.md
      - Strategies: api/strategies.md
      - Populations and the expectation: api/populations.md
      - Callbacks: api/callbacks.md
      - Behaviours: api/behaviors.md
      - Envs: api/envs.md
      - Policies and export: api/export.md
      - Loggers and evaluation: api/loggers.md
      - Backends and engines: api/backends.md
      - Errors: api/errors.md
