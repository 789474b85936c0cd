site_name: inon
site_description: Did the dropped object land IN or ON the other? RGB-D scans plus static object data.
docs_dir: docs
site_dir: site
strict: true
theme:
  name: mkdocs
nav:
  - Home: index.md
  - Install: install.md
  - Reproducing the paper: reproducing.md
  - Your data: your-data.md
  - Learning on your robot: adaptation.md
  - Serving: serving.md
  - The shipped detector: detector.md
  - Parallel runs: parallel.md
  - Simulator: simulator.md
  - Formats: formats.md
  - Reliability: reliability.md
  - Robustness: robustness.md
  - How inon differs from the paper: paper-differences.md
  - Benchmarks: benchmarks.md
  - Architecture: architecture.md
  - Research notes:
      - Label limits of Robot Pairs: research/robot-pairs-labels.md
      - Egocentric attention: research/egocentric-attention.md
      - Visibility report (kept): research/egocentric-attention/visibility_3011997ff0.md
      - Sim-to-sim pretraining: research/sim2sim-pretraining.md
  - API reference:
      - inon.data: api/data.md
      - inon.objects: api/objects.md
      - inon.ingest: api/ingest.md
      - inon.trials: api/trials.md
      - inon.features: api/features.md
      - inon.models: api/models.md
      - inon.train: api/train.md
      - inon.predict: api/predict.md
      - inon.experiments: api/experiments.md
      - inon.sim: api/sim.md
      - inon.parallel: api/parallel.md
      - inon.serve: api/serve.md
      - inon.report: api/report.md
validation:
  # a page not in the nav is still built (and says so); a broken link or reference fails
  omitted_files: info
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            show_if_no_docstring: false
            show_submodules: false
markdown_extensions:
  - toc:
      permalink: true
  - admonition
  - tables
  - fenced_code
