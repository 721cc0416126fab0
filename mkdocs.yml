# The documentation site: `make docs` builds it with warnings as errors (mkdocs build --strict).
site_name: irlkit
site_description: Inverse reinforcement learning with checked LPs, batched simulators and experts.
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Results: results.md
  - Demonstrations: demonstrations.md
  - Tasks: tasks.md
  - Benchmark: bench.md
  - Peers: peers.md
  - Acrobot: acrobot.md
  - Recording: recording.md
  - Metrics: metrics.md
  - Activity: activity.md
  - Performance: performance.md
  - Layout: layout.md
  - API: api.md
markdown_extensions:
  - admonition
  - pymdownx.details
  - pymdownx.superfences
  - tables
  - toc:
      permalink: true
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            # Some docstrings name two parameters in one entry ("get_state, set_state") and
            # many give no types (the signature has them): neither is an error of the page.
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            show_signature_annotations: true
            separate_signature: true
