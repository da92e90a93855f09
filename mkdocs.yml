# The documentation site: `pip install ".[docs]"`, then `mkdocs serve` (live preview) or
# `mkdocs build --strict` (the site in site/). tests/test_docs_site.py builds it.
site_name: pinfivebar
site_description: Model, simulate and control planar five-bar and parallelogram robots on Pinocchio.
# No repo_url: the project has no public repository to link to.
docs_dir: docs
strict: true

# Files in docs/ that are not pages: the figures' script and the build's hooks.
exclude_docs: |
  make_figures.py
  _hooks/

# The walkthrough notebook lives in notebooks/; the hook adds it to the site's files.
hooks:
  - docs/_hooks/walkthrough.py

watch:
  - src/pinfivebar
  - notebooks

theme:
  name: material
  # The site works offline: no web fonts (the system's), and the maths renderer bundled.
  font: false
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - toc.follow

nav:
  - Getting started: index.md
  - Tutorial walkthrough: walkthrough.ipynb
  - How-to guides:
      - A custom geometry: how-to/custom-geometry.md
      - A custom controller: how-to/custom-controller.md
      - Gravity and working modes: how-to/gravity-and-modes.md
      - The fastest cycle: how-to/fastest-cycle.md
      - A haptic device: how-to/haptics.md
      - Through the singularity: how-to/crossing.md
      - Sweeps on a pool or a cluster: how-to/sweeps.md
      - Reading a result: how-to/results.md
      - Exporting a scene: how-to/scene.md
  - Explanations:
      - The tree and the loop closure: explanations/loop-closure.md
      - Motor coordinates and S: explanations/motor-coordinates.md
      - The sampled loop's stability: explanations/sampled-loop-stability.md
  - API reference:
      - pinfivebar: reference/index.md
      - model: reference/model.md
      - backends: reference/backends.md
      - robot: reference/robot.md
      - io: reference/io.md
      - control: reference/control.md
      - planning: reference/planning.md
      - simulation: reference/simulation.md
      - haptics: reference/haptics.md
      - identification: reference/identification.md
      - viz: reference/viz.md
      - tutorial: reference/tutorial.md
      - apps: reference/apps.md
      - exceptions: reference/exceptions.md

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences

# MathJax 3.2.2, bundled (docs/javascripts/mathjax/: its tex-mml-chtml component, the fonts
# it loads and its licence), so that the maths renders without a network.
extra_javascript:
  - javascripts/mathjax.js
  - javascripts/mathjax/tex-mml-chtml.js

plugins:
  - search
  - mkdocs-jupyter:
      include: ["walkthrough.ipynb"]
      # Executed at every build, so the page shows what today's code computes; the
      # notebook itself stays stored without outputs.
      execute: true
      allow_errors: false
      cache: false
      include_source: true
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            # Parameters without type hints (written as "Args:" only) are not errors.
            docstring_options:
              warn_missing_types: false
            # Sphinx roles and ".. math::" blocks of the docstrings as Markdown.
            extensions:
              - docs/_hooks/rst_docstrings.py:RstDocstrings
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: false
            show_if_no_docstring: false
