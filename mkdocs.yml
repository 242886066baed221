# The documentation site: `pip install -e ".[docs]"`, then `mkdocs build --strict` (or `mkdocs serve`).
#
# Why MkDocs Material with mkdocstrings-python: the project's documents and the result pages that
# `radar-avoid bench` and `radar-avoid ablation` write (docs/bench.md, docs/ablation.md) are
# Markdown already, so they are pages of the site as they are; the API reference is generated from
# the docstrings (read from the source, nothing is imported) by mkdocstrings.
site_name: radar-avoid-gym
site_description: Gymnasium environments for reactive UAV obstacle avoidance with a crude radar
docs_dir: docs
# the griffe extension of the API reference is code, not a page
exclude_docs: |
  /_ext/
strict: true

theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections
    - navigation.top
    - search.highlight

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      # the changelog page includes CHANGELOG.md from the repository root
      base_path: [!relative $config_dir]
      check_paths: true

validation:
  nav:
    omitted_files: info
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
          # `radar_avoid_gym` from its folder; `baselines` and `training` from theirs (they are
          # installed as radar_avoid_gym.baselines / radar_avoid_gym.training, see pyproject.toml)
          paths: [.]
          options:
            # the env classes' docstrings are assembled when the classes are defined
            extensions:
              - docs/_ext/runtime_docstrings.py:RuntimeDocstrings:
                  objects:
                    - radar_avoid_gym.envs.radar_avoid.RadarAvoid2DEnv
                    - radar_avoid_gym.envs.radar_avoid.RadarAvoid3DEnv
            docstring_style: sphinx
            # the docstrings' own lint (e.g. a class documenting its dataclass fields as params)
            # is not a fault of the site
            docstring_options:
              warnings: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true

nav:
  - Home: index.md
  - Environments:
      - The environments and their spaces: envs.md
      - Vector environments and SB3: vector.md
      - Moving obstacles: moving.md
      - Several vehicles (PettingZoo): multi.md
      - Gallery of the fields: gallery.md
  - Reactive laws:
      - The paper's laws: laws.md
      - A wall-following variant: wall-follow.md
  - Beyond the paper:
      - Guarantees and their falsification: guarantees.md
      - The sensor dense fields need: sensors.md
  - Training: training.md
  - The bench:
      - The bench: benchmark.md
      - Bench results (generated): bench.md
      - Ablation results (generated): ablation.md
  - Beyond one machine (Ray): ray.md
  - Speed:
      - The compiled core: speed.md
      - Speed as measured (generated): perf.md
  - The paper, reproduced: paper.md
  - Design and layout: design.md
  - API reference:
      - Overview: reference/index.md
      - Environments: reference/envs.md
      - Configuration and observation: reference/config.md
      - Fields and geometry: reference/fields.md
      - Moving obstacles: reference/moving.md
      - Several vehicles: reference/multi.md
      - Reactive laws: reference/baselines.md
      - Evaluation and scenarios: reference/evaluation.md
      - Training: reference/training.md
      - Rendering: reference/render.md
  - About:
      - About and contributing: about.md
      - Changelog: changelog.md
