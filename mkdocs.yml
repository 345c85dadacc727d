site_name: yawtune
site_description: Replay, score, tune and emulate the AQopter18 magnetic yaw-drift compensation filter
docs_dir: docs
site_dir: site
strict: true
nav:
  - Home: index.md
  - Command line: cli.md
  - Logs and mappings: logs.md
  - Design: design.md
  - Architecture: architecture.md
  - Emulator: emulator.md
  - Optimise: optimise.md
  - Variants: variants.md
  - Real data: realdata.md
  - Performance: performance.md
  - Performance, earlier rounds: performance-history.md
  - API reference: api.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            show_source: false
            docstring_style: sphinx
            show_root_heading: true
            members_order: source
