site_name: smismo
site_description: >-
  Separate meter-in separate meter-out hydraulic actuators: modelled, analysed, controlled,
  exported and identified.
docs_dir: docs
site_dir: site
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    primary: indigo
hooks:
  - docs/hooks/examples.py
  - docs/hooks/report_tables.py
  - docs/hooks/benchmarks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            filters: ["!^_"]
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
exclude_docs: |
  /hooks/
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - User guide:
      - The model: guide/model.md
      - Operating points and linear models: guide/operating-points.md
      - Analysis: guide/analysis.md
      - Controllers and simulation: guide/controllers.md
      - Scenarios and the real axis: guide/real-axis.md
      - Independent metering: guide/metering.md
      - Supplies and several axes: guide/supplies.md
      - Virtual commissioning: guide/commissioning.md
      - Studies and Dask: guide/studies.md
      - Export: guide/export.md
      - Identification: guide/identification.md
  - Tutorial: tutorial.md
  - Reproducing the thesis: thesis.md
  - Benchmarks: benchmarks.md
  - API reference: api.md
  - Development: development.md
  - Changelog: changelog.md
