site_name: assembly-solver
site_description: A geometric assembly solver for pipe and mesh fitting
docs_dir: docs
site_dir: site
theme:
  name: readthedocs
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Spec files: spec.md
  - Commands: commands.md
  - Solvers: solvers.md
  - Conventions: conventions.md
  - Benchmarks: benchmarks.md
  - Architecture: architecture.md
