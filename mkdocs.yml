# The documentation site: `mkdocs build --strict` (CI), `mkdocs serve` to read it locally.
site_name: pipealign
site_description: A vision-in-the-loop benchmark for aligning large pipes by fisheye camera and laser ring
docs_dir: docs
exclude_docs: |
  hooks/

site_dir: site
use_directory_urls: false  # the built site reads from the disk too (file://)
strict: true
theme:
  name: material
  features: [navigation.sections, navigation.top, content.code.copy, search.highlight]
  palette: {primary: blue grey}
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts: concepts.md
  - Controllers: controllers.md
  - Benchmarks and statistics: benchmarks.md
  - The suite and leaderboard: suite.md
  - Evaluate your controller: evaluate.md
  - Tuning: tuning.md
  - Training learned controllers: training.md
  - Calibration and Table 1: calibration.md
  - The realistic world: realistic-world.md
  - The seed's protocol: seed-protocol.md
  - The seed's system: seed.md
  - Reproducibility: reproducibility.md
  - Security: security.md
  - Performance: performance.md
  - Command line: cli.md
  - Design: design.md
  - API reference:
      - Environment: reference/envs.md
      - Controllers: reference/controllers.md
      - Benchmarks: reference/benchmarks.md
markdown_extensions:
  - admonition
  - tables
  - attr_list
  - toc: {permalink: true}
  - pymdownx.superfences
  - pymdownx.details
hooks: [docs/hooks/package_layout.py, docs/hooks/cli_reference.py]
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [build/api-src]  # the sources laid out as installed (docs/hooks/package_layout.py)
          options:
            show_source: false
            show_root_heading: true
            docstring_style: sphinx
            extensions: [docs/hooks/sphinx_roles.py:SphinxRoles]  # roles as cross-references
            members_order: source
            show_if_no_docstring: false
            filters: ["!^_"]
