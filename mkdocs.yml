site_name: tunnel-jax
site_description: JAX-vectorised batch simulator for the seismic protection of utility-tunnel contents (isolated frame + HMDI).
repo_name: tunnel-jax
strict: true
# the griffe extension the API pages load (not a page)
exclude_docs: |
  _griffe_equinox.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - toc.follow
  palette:
    scheme: default
    primary: grey
    accent: blue grey

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
      toc_depth: 3
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details
  - pymdownx.snippets:
      base_path: [.]
      check_paths: true

extra_javascript:
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js

plugins:
  - search
  - mkdocs-jupyter:
      execute: false
      include_source: true
      include: ["notebooks/*.ipynb"]
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            # The docstrings are markdown with **Arguments:** / **Returns:**
            # headings (as equinox and diffrax write them): render them as they
            # are, without parsing sections.
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            members_order: source
            show_submodules: false
            show_if_no_docstring: true
            separate_signature: true
            show_signature_annotations: false
            heading_level: 2
            inherited_members: false
            filters: ["!^_"]
            # equinox fields as `name: type = default`, not `= eqx.field(...)`
            extensions:
              - docs/_griffe_equinox.py:EquinoxFields

nav:
  - Home: index.md
  - User guide: guide.md
  - The paper's figures: figures.md
  - Reproduction report: reproduction.md
  - Beyond one machine: distributed.md
  - Random vibration: stochastic.md
  - Notebooks:
      - Model and hysteresis: notebooks/1_model_and_hysteresis.ipynb
      - Harmonic response: notebooks/2_harmonic_response.ipynb
      - Seismic maps: notebooks/3_seismic_maps.ipynb
      - Gradient design: notebooks/4_gradient_design.ipynb
      - Code assessment: notebooks/5_code_assessment.ipynb
      - Reproduction report: notebooks/6_reproduction.ipynb
      - Random vibration: notebooks/7_random_vibration.ipynb
  - API reference:
      - tunnel_jax: api/index.md
      - model: api/model.md
      - ground: api/ground.md
      - systems: api/systems.md
      - solve: api/solve.md
      - runner: api/runner.md
      - studies: api/studies.md
      - stochastic: api/stochastic.md
      - assess: api/assess.md
      - reproduction: api/reproduction.md
      - plot and figures: api/plot.md
      - validate: api/validate.md
      - command line: api/cli.md
