# The documentation site: `make docs` builds it with `mkdocs build --strict` into site/ (open site/index.html).
# Offline by design: no web fonts (font: false), the Material offline plugin (search works from file://),
# no CDN. The reference pages are generated from the code at build time by docs/hooks.py.
site_name: uavbench
site_description: An exact-vs-heuristic benchmark harness for multi-UAV route planning
docs_dir: docs
site_dir: site
use_directory_urls: false
strict: true
exclude_docs: |
  *.py
  __pycache__/

theme:
  name: material
  font: false
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: indigo
      toggle:
        icon: material/brightness-7
        name: dark mode
    - scheme: slate
      primary: indigo
      toggle:
        icon: material/brightness-4
        name: light mode

hooks:
  - docs/hooks.py

plugins:
  - search
  - offline
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            docstring_style: google
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]
            heading_level: 2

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
  - pymdownx.inlinehilite
  - pymdownx.superfences

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorials:
      - Score your own heuristic: tutorials/score-your-heuristic.md
      - Add instances: tutorials/add-instances.md
      - Plan in the browser: tutorials/plan-in-browser.md
      - Export flight plans: tutorials/export-flight-plans.md
  - How-to guides:
      - Run experiments: how-to/run-experiments.md
      - Certify lower bounds: how-to/certify-bounds.md
      - Pareto fronts: how-to/pareto-fronts.md
      - Dynamic missions: how-to/dynamic-missions.md
      - Geographic missions: how-to/geographic-missions.md
  - Methods:
      - Cost models: methods/cost-models.md
      - Integer programs: methods/ilp.md
      - Dynamic programming: methods/dp.md
      - The ant colony: methods/colony.md
      - Certified bounds: methods/bounds.md
      - Proof trees: methods/proof-trees.md
      - Pareto fronts: methods/fronts.md
      - Dynamic obstacles: methods/dynamic-obstacles.md
      - Energy: methods/energy.md
      - The validator: methods/validator.md
  - Reference:
      - Command line: reference/cli.md
      - Solvers and statuses: reference/solvers.md
      - Instance files: reference/instance-format.md
      - Experiments and results store: reference/experiments.md
      - The report: reference/report.md
      - Flight plans: reference/flight-plans.md
      - The planner server: reference/planner.md
      - Certificates: reference/certificates.md
      - Python API: reference/api.md
  - Results:
      - Overview: results/index.md
      - Performance: results/performance.md
      - Quality: results/quality.md
  - About:
      - Citing: about/citing.md
      - Licence: about/license.md
      - Contributing: about/contributing.md
      - Changelog: about/changelog.md

extra_css:
  - assets/stylesheets/extra.css

extra:
  # the offline plugin's search runs from file:// through this shim; vendored, so that it is not fetched
  # from a CDN (the plugin adds the CDN copy only when no polyfill named iframe-worker is listed)
  polyfills:
    - assets/javascripts/iframe-worker-shim.js
