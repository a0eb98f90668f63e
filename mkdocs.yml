site_name: vo-gym
site_description: Robot local planning among moving obstacles — a Gymnasium env with a GBM robot, VO and VO-MPC planners, and RL baselines.
repo_url: https://github.com/vo-gym/vo-gym
edit_uri: ""
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  scripts/
  forecast.json
  results/*/*.md

validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
  palette:
    - scheme: default
      primary: indigo

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.arithmatex:
      generic: true

plugins:
  - search
  - gen-files:
      scripts:
        - docs/scripts/gen_pages.py
  - literate-nav:
      nav_file: SUMMARY.md
  - mkdocs-jupyter:
      execute: false
      include: ["notebooks/*.ipynb"]
      include_source: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            extensions:
              - docs/scripts/griffe_docstrings.py:ProjectDocstrings
            docstring_style: google
            show_source: false
            show_root_heading: false
            show_submodules: false
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]
            heading_level: 2

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Environments: envs/
  - Guide:
      - The environment: guide/environment.md
      - The planners: guide/planners.md
      - Evaluation and the command line: guide/evaluation.md
      - Crowds: guide/crowds.md
      - "SARL, trained here": guide/sarl.md
      - Training RL agents: guide/rl.md
      - Benchmark suites and Ray: benchmarks.md
  - Environments: envs/
  - Planners: planners/
  - Results: results/
  - Research log: research-log.md
  - Tutorials:
      - Add a scenario: tutorials/add-scenario.md
      - Add a planner: tutorials/add-planner.md
  - Forecast accuracy: forecast.md
  - Performance record: performance.md
  - Notebooks: notebooks/
  - Command line: cli.md
  - Development:
      - Development: development.md
      - Layout: layout.md
  - API reference: api/
