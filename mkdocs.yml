site_name: lsdiff-env
site_description: >-
  A rear-wheel-drive car with an electronically controlled limited-slip differential:
  a Gymnasium benchmark and steady-state handling analysis (Greco 2007)
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

exclude_docs: |
  gen_tables.py
  griffe_runtime_docs.py

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The environment: environment.md
  - The vehicle model: model.md
  - Handling analysis: handling.md
  - Controllers: controllers.md
  - The benchmark: benchmark.md
  - Benchmark your own policy: your-policy.md
  - Leaderboard: leaderboard.md
  - Training: training.md
  - Performance: performance.md
  - Running on a cluster: cluster.md
  - Design: design.md
  - Experiments:
      - experiments/index.md
      - Fixed policies: experiments/fixed-policies.md
      - The oracle: experiments/oracle.md
      - Selection: experiments/selection.md
      - The seed-blind oracle: experiments/seed-blind.md
      - The state machine: experiments/state-machine.md
      - PPO: experiments/ppo.md
      - Model-predictive control: experiments/mpc.md
      - Distillation: experiments/distillation.md
  - API reference:
      - lsdiff_env: api/lsdiff_env.md
      - agents: api/agents.md
      - agents.bench: api/bench.md

markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/griffe_runtime_docs.py:RuntimeDocstrings
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 3
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            merge_init_into_class: true

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
