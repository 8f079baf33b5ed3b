site_name: riser-cosim
site_description: >-
  FMI co-simulation of a 3-D riser-vessel system with an adaptive fuzzy fault-tolerant
  controller, run from SSP 1.0 system descriptions
repo_name: riser-cosim
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.tabs
    - navigation.sections
    - navigation.indexes
    - navigation.top
    - navigation.footer
    - toc.follow
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: indigo

extra_css:
  - stylesheets/extra.css

hooks:
  - docs/hooks.py

exclude_docs: |
  hooks.py
  griffe_records.py
  *.json

markdown_extensions:
  - admonition
  - attr_list
  - def_list
  - footnotes
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/griffe_records.py:RecordsAsDataclasses
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            heading_level: 2
            members_order: source
            show_if_no_docstring: false
            filters: ["!^_"]

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Getting started:
      - getting-started/index.md
      - Concepts and notation: getting-started/concepts.md
      - The paper scenario: getting-started/paper-scenario.md
      - Reading the results: getting-started/results.md
      - The figures: getting-started/figures.md
  - User guide:
      - guide/index.md
      - Running systems: guide/running.md
      - SSP files: guide/ssp-files.md
      - Systems from elsewhere: guide/foreign-systems.md
      - Scenarios: guide/scenarios.md
      - Sweeps: guide/sweeps.md
      - Comparing controllers: guide/comparing.md
      - Your own controller: guide/own-controller.md
      - Plots: guide/plots.md
      - Python API walk-through: guide/python-api.md
      - Observers, manipulators, algorithms: guide/extending.md
      - The FMUs in other tools: guide/other-tools.md
      - Native FMUs: guide/native-fmus.md
  - Reference:
      - reference/index.md
      - Command line: reference/cli.md
      - FMU variables: reference/fmus.md
      - SSP elements: reference/ssp-elements.md
      - Reliability promises: reference/reliability.md
      - Values and time grids: reference/values.md
      - Limits: reference/limits.md
      - Files it writes: reference/files.md
      - Python API: reference/api.md
      - Components:
          - Plant: reference/components/plant.md
          - Actuator: reference/components/actuator.md
          - Controller: reference/components/controller.md
  - The paper:
      - the-paper/index.md
      - The reproduction: paper.md
      - What holds of the claims: the-paper/claims.md
      - Tuning: the-paper/tuning.md
      - Choices and deviations: the-paper/choices.md
  - Development:
      - development/index.md
      - Architecture: development/architecture.md
      - Verification: development/verification.md
      - Performance: development/performance.md
      - Mutation testing: development/mutation.md
      - Releasing: development/release.md
      - Changelog: development/changelog.md
