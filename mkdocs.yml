# The documentation site: `mkdocs serve` (live preview at http://127.0.0.1:8000),
# `mkdocs build --strict` (into site/; CI fails on a broken link or reference).
site_name: macroswarm
site_description: Program swarms by composing collective behaviours — MacroSwarm in Python.
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  *.py
  hooks/
  __pycache__/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - navigation.indexes
    - search.highlight
    - content.code.copy
  palette:
    - scheme: default
      primary: indigo

hooks:
  - docs/hooks/reference.py
  - docs/hooks/catalogue.py
  - docs/hooks/repo_links.py

plugins:
  - search
  - mkdocs-jupyter:
      include: ["notebooks/*.ipynb"]
      # the notebooks are stored without outputs (the suite runs them); set
      # MACROSWARM_DOCS_EXECUTE=true to run them while building (a few minutes)
      execute: !ENV [MACROSWARM_DOCS_EXECUTE, false]
      allow_errors: false
      include_source: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            extensions:
              - docs/hooks/griffe_examples.py:ExampleSections
            docstring_style: google
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: false
            show_root_toc_entry: false
            members_order: source
            filters: ["!^_"]
            show_submodules: false
            heading_level: 2
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: false

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts: concepts.md
  - Tutorial:
      - tutorial/index.md
      - 1. Write a block: tutorial/block.md
      - 2. Run a scenario: tutorial/scenario.md
      - 3. Sweep a parameter: tutorial/sweep.md
      - 4. Reproduce a paper claim: tutorial/reproduce.md
      - 5. Deploy to local devices: tutorial/devices.md
  - How-to:
      - howto/index.md
      - Your own scenario file: howto/scenario-file.md
      - A custom metric: howto/metric.md
      - A Dask cluster: howto/dask.md
      - Run on a GPU: howto/gpu.md
      - Device bodies: howto/bodies.md
      - Notebooks and inline results: howto/notebooks.md
  - Notebooks:
      - A first program: notebooks/first-program.ipynb
      - The paper's V under faults: notebooks/v-under-faults.ipynb
      - A sweep and its figure: notebooks/sweep.ipynb
      - Devices on loopback: notebooks/devices-loopback.ipynb
  - Guides:
      - The language: language.md
      - The block library: blocks.md
      - Block catalogue: catalogue.md
      - Simulation: simulation.md
      - The command line: cli.md
      - Experiments and sweeps: experiments.md
      - The viewer: viewer.md
      - Real devices: runtime.md
      - Learnable swarms: learn.md
      - Scenario notes: scenarios-notes.md
  - Reproduction:
      - reproduction.md
      - The paper preset: reproduction-paper.md
      - The quick preset: reproduction-quick.md
      - The artifact preset: reproduction-artifact.md
      - The artifact, quick: reproduction-artifact-quick.md
      - Side by side: reproduction-side-by-side.md
  - API reference: reference/index.md
