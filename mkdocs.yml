site_name: rotorjax
site_description: Rotors on active magnetic bearings with internal damping and Adaptive Disturbance Rejection, in JAX
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  hooks.py
  griffe_lazy.py
  javascripts/vendor/README.md
hooks:
  - docs/hooks.py

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.snippets:
      check_paths: true
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true

extra_javascript:  # MathJax vendored (docs/javascripts/vendor/README.md): the math renders offline
  - javascripts/mathjax.js
  - javascripts/vendor/mathjax-3.2.2-tex-svg-full.js

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/griffe_lazy.py:LazyExports
            docstring_style: numpy
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
              warnings: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            show_signature_annotations: false
            separate_signature: true

nav:
  - Home: index.md
  - User's guide:
      - Reproduce the thesis: reproduce.md
      - The command line: cli.md
      - Sweeps and stability maps: sweeps.md
      - Unbalance response and ISO 14839-3 margins: response.md
      - Synchronous baselines beside ADR: baselines.md
      - Sampled-data mode: sampled.md
      - Speed run-up: runup.md
      - Touchdown on the retainer bearing: touchdown.md
      - Tuning and sensitivities: tuning.md
      - Identification from measured records: identify.md
      - Rotor finite elements: fem.md
      - Your own rotor system: system.md
      - Models and presets: models.md
      - Flexible hub notes: flexhub_notes.md
      - Flexible shaft notes: flexshaft_notes.md
      - Where the thesis disagrees with itself: disagreements.md
      - python-control export: interop.md
      - Solver notes: solver.md
      - Benchmarks: benchmarks.md
      - Tests: tests.md
  - The thesis' models: thesis_models.md
  - API reference:
      - rotorjax: api/index.md
      - rotorjax.amb: api/amb.md
      - rotorjax.analysis: api/analysis.md
      - rotorjax.campbell: api/campbell.md
      - rotorjax.floquet: api/floquet.md
      - rotorjax.controllers: api/controllers.md
      - rotorjax.etd: api/etd.md
      - rotorjax.fem: api/fem.md
      - rotorjax.identification: api/identification.md
      - rotorjax.interop: api/interop.md
      - rotorjax.loop: api/loop.md
      - rotorjax.margins: api/margins.md
      - rotorjax.metrics: api/metrics.md
      - rotorjax.models: api/models.md
      - rotorjax.params: api/params.md
      - rotorjax.plants: api/plants.md
      - rotorjax.plotting: api/plotting.md
      - rotorjax.reproduce: api/reproduce.md
      - rotorjax.response: api/response.md
      - rotorjax.sampled: api/sampled.md
      - rotorjax.scenarios: api/scenarios.md
      - rotorjax.simulate: api/simulate.md
      - rotorjax.sweep: api/sweep.md
      - rotorjax.sweep_io: api/sweep_io.md
      - rotorjax.touchdown: api/touchdown.md
      - rotorjax.tuning: api/tuning.md
