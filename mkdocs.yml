site_name: taskspace
site_description: Task-space control of any serial robot arm (J⁻¹, pseudo-inverse, DLS, Jᵀ) on PMDC motors, built on Pinocchio
docs_dir: docs
strict: true
exclude_docs: |
  griffe_rst.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - def_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details
  - pymdownx.arithmatex:
      generic: true

extra_javascript:
  - javascripts/mathjax.js
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            extensions:
              - docs/griffe_rst.py:RstToMarkdown
            docstring_options:
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            heading_level: 2
            merge_init_into_class: true
            filters: ["!^_"]

nav:
  - Home: index.md
  - Guide:
      - The arm: guide/arm.md
      - Motors: guide/motors.md
      - The plant: guide/plant.md
      - What the plant models: guide/plant-model.md
      - Controllers and mappings: guide/controllers.md
      - Joint limits and verdicts: guide/limits.md
      - Gains: guide/gains.md
      - Pose tasks and redundancy: guide/pose-tasks.md
      - Simulation: guide/simulation.md
      - Use on a real robot: guide/real-robot.md
      - Keeping results: guide/results.md
      - Identification: guide/identification.md
      - Denavit–Hartenberg tables: guide/dh.md
      - Meshcat viewer: guide/viewer.md
      - Command line: guide/cli.md
      - Errors and warnings: guide/errors.md
  - The paper: paper.md
  - Scaling: scaling.md
  - API reference:
      - Arm: api/arm.md
      - Trajectories: api/trajectories.md
      - Motors: api/motor.md
      - Plant: api/plant.md
      - Controllers: api/controller.md
      - Mappings: api/mappings.md
      - PID: api/pid.md
      - Gains: api/gains.md
      - Stability: api/stability.md
      - Simulation: api/simulate.md
      - Sensors: api/sensors.md
      - Result: api/result.md
      - Own loop and plants: api/own-loop.md
      - Identification: api/identify.md
      - D-H tables: api/dh.md
      - Viewer: api/viewer.md
      - Studies: api/studies.md
      - Sweeps: api/sweep.md
      - Command line: api/cli.md
      - Errors: api/errors.md
