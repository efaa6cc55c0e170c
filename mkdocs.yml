# The guide and the API reference: `mkdocs build` (strict: any warning fails the build).
# pip install ".[docs]" && mkdocs build   ->   site/index.html
site_name: jibsway
site_description: "Tower-crane simulation and anti-sway control: the guide and the API reference"
docs_dir: docs
site_dir: site
strict: true
# the helpers beside the pages are not pages
exclude_docs: |
  *.py
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - toc.follow
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            docstring_options:
              warn_missing_types: false
            extensions:
              - docs/griffe_sphinx_roles.py
            filters: ["!^_"]
            members_order: source
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            line_length: 88
            signature_crossrefs: true
            relative_crossrefs: true
            scoped_crossrefs: true
            merge_init_into_class: true
            heading_level: 2
markdown_extensions:
  - admonition
  - attr_list
  # fenced code inside list items (python-markdown's own fences stop at a list)
  - pymdownx.superfences
  - tables
  - toc:
      permalink: true
nav:
  - Home: index.md
  - Guide:
      - The model: guide/model.md
      - "The engine: modes and devices": guide/engine.md
      - Run statuses, events and metrics: guide/runs.md
      - Controllers: guide/controllers.md
      - Real-scale cranes: guide/cranes.md
      - Your own controller: guide/own-controller.md
      - Input shaping and turbulent wind: guide/shaping-and-wind.md
      - Output files and folders: guide/outputs.md
      - Provenance: guide/provenance.md
      - Compiling and the kernel cache: guide/compile-cache.md
      - Gymnasium: guide/gym.md
      - python-control: guide/interop.md
  - Commands:
      - commands/index.md
      - simulate: commands/simulate.md
      - plot: commands/plot.md
      - reproduce: commands/reproduce.md
      - robustness: commands/robustness.md
      - defaults: commands/defaults.md
      - sweep: commands/sweep.md
      - view: commands/view.md
      - animate: commands/animate.md
      - linearize: commands/linearize.md
      - league: commands/league.md
      - identify: commands/identify.md
      - record: commands/record.md
      - tune: commands/tune.md
      - export-fmu: commands/export-fmu.md
      - scenarios: commands/scenarios.md
      - provenance: commands/provenance.md
  - Scenario reference: reference/scenario.md
  - Reproducing the paper: paper/index.md
  - Background:
      - The Lyapunov-consistent RASMC: rasmc-consistent.md
      - Input shaping while hoisting: input_shaping.md
  - Performance: performance.md
  - Architecture: architecture.md
  - API reference:
      - Overview: api/index.md
      - Top-level API: api/api.md
      - Scenarios: api/scenario.md
      - Engine and results: api/engine.md
      - Controllers: api/controllers.md
      - Model: api/model.md
      - Analysis: api/analysis.md
      - Campaigns and sweeps: api/sweep.md
      - League: api/league.md
      - Interop (python-control, FMU): api/interop.md
      - Errors: api/errors.md
