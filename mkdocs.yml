site_name: coe-mj
site_description: A MuJoCo goal-reaching benchmark built around the Compositional Optimality Equation (COE)
docs_dir: docs
site_dir: build/site
strict: true
theme:
  name: material
  font: false  # the system fonts: no request to Google Fonts (offline readers, privacy)
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - toc.follow
extra_css:
  - stylesheets/extra.css
markdown_extensions:
  - tables
  - def_list
  - attr_list
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.details
hooks:
  - docs/hooks/results_files.py
  - docs/hooks/glossary_links.py
exclude_docs: |
  hooks/
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: info
    unrecognized_links: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Environments: environments.md
  - Agents and variants: agents.md
  - Composition-aware agents: field-agents.md
  - Your own agent: own-agent.md
  - Evaluation protocol: protocol.md
  - Results:
      - results/index.md
      - The paper's gridworld (Table 2): results/continuous-grid.md
      - ContinuousGridDiscrete-v0: results/continuous-grid-discrete.md
      - PointMassGrid-v0: results/point-mass-grid.md
      - PointMaze_UMaze-v3: results/umaze.md
      - PointMaze_Medium-v3: results/medium.md
      - PointMaze_Large-v3: results/large.md
      - FetchReach-v4: results/fetchreach.md
      - FetchPush-v4: results/fetchpush.md
      - AntMaze_UMaze-v5: results/antmaze.md
      - "References: the oracle": results/references.md
      - "Benches: every bench JSON": results/speed.md
  - Findings: findings.md
  - Lab notes: lab-notes.md
  - Tabular value iteration (Table 1): tabular.md
  - Sweeps and reports: sweeps.md
  - Sweeps on a cluster: cluster.md
  - "Speed: what each part costs": speed.md
  - Reproducing: reproducing.md
  - CLI reference: reference/cli.md
  - Configuration reference: reference/config.md
  - Errors and checkpoints: errors.md
  - Contributing: contributing.md
  - Glossary: glossary.md
  - Status: status.md
