# The documentation site: `make docs` builds it into site/; `.ci/docs` builds it in CI.
# `mkdocs build --strict` turns every warning below into an error: a broken link or anchor, a page
# missing from the nav, or a nav entry without its page fails the build.
site_name: vehcan
site_description: Vehicle-dynamics estimation (tyre forces, mass, velocity) as a CAN-bus service, with a 14-DOF plant to validate it
docs_dir: docs
site_dir: site

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.suggest

# Not pages: the hook's source, and README material kept for the service page's author.
exclude_docs: |
  hooks/
  _service_from_readme.md

hooks:
  - docs/hooks/cli_reference.py   # cli.md from the commands' own argparse parsers, at build time

markdown_extensions:
  - attr_list                     # explicit heading anchors: ## Title {#anchor}
  - admonition
  - tables
  - toc:
      permalink: true

validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

nav:
  - Overview: index.md
  - Getting started: getting-started.md
  - The plant: plant.md
  - The estimators: estimators.md
  - Validation: validation.md
  - Campaigns: campaigns.md
  - On the bus: bus.md
  - Cars: cars.md
  - The service: service.md
  - Monitor: monitor.md
  - Outputs: outputs.md
  - Faults: faults.md
  - Performance: performance.md
  - Architecture: architecture.md
  - CLI reference: cli.md
