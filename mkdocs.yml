# The API reference: `mkdocs build` (strict: any warning fails the build).
# pip install ".[docs]" && mkdocs build   ->   site/index.html
site_name: jibsway API reference
site_description: The Python API of jibsway, from its docstrings
docs_dir: docs/api
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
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
            signature_crossrefs: true
            relative_crossrefs: true
            scoped_crossrefs: true
            merge_init_into_class: true
            heading_level: 2
markdown_extensions:
  - admonition
  - toc:
      permalink: true
nav:
  - Overview: index.md
  - Top-level API: api.md
  - Scenarios: scenario.md
  - Engine and results: engine.md
  - Controllers: controllers.md
  - Model: model.md
  - Analysis: analysis.md
  - Sweeps: sweep.md
  - League: league.md
  - Interop (python-control, FMU): interop.md
  - Errors: errors.md
