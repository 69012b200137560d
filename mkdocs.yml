site_name: tetherkite
site_description: Simulator and ground-side force-feedback controller for a drone tethered to a moving rover
docs_dir: docs
# the built site opens from the file system (file://) as well as from a server
use_directory_urls: false
strict: true

theme:
  name: material
  font: false          # the system's fonts: the site needs no network
  features:
    - navigation.sections
    - navigation.expand
    - navigation.top
    - navigation.footer
    - navigation.indexes
    - navigation.tracking
    - toc.follow
    - search.highlight
    - search.suggest
    - content.code.copy

extra_css:
  - stylesheets/extra.css

plugins:
  - search

hooks:
  - docs/hooks/scenario_reference.py

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.details
  - pymdownx.superfences:
      custom_fences:
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format

validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn

exclude_docs: |
  hooks/

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Scenario reference: scenarios.md
  - MAVLink interface: interfaces.md
  - Models:
      - Control laws: control-laws.md
      - Tether, winch and wind: models.md
      - "Wind: the adaptive estimate": wind.md
  - Faults and failsafes: faults.md
  - Sweeps and clusters: sweeps.md
  - Other clients:
      - PX4 SITL, MAVSDK, MAVProxy, QGroundControl: clients.md
      - PX4 parity notes: px4-parity-notes.md
  - Architecture: architecture.md
  - Performance: performance.md
