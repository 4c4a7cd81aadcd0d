# The docs site: mkdocs build --strict (CI: .ci/run; tests/test_docs_site.py). strict
# turns every warning into an error: a broken link between pages, a reference to a
# Python name that no longer exists, a docstring that does not parse.
site_name: pcm
site_description: Parallel continuum manipulators - Cosserat-rod statics, kinematics, stability and dynamics
repo_name: pcm
docs_dir: docs
site_dir: site
strict: true
theme:
  name: mkdocs
  navigation_depth: 3
  # Code is coloured by pygments at build time (pymdownx.highlight, docs/css/pygments.css):
  # the theme's highlight.js would load from a CDN, and the site should work offline.
  highlightjs: false
extra_css:
  - css/pygments.css
  - css/site.css
# docs_hooks.py: pages cut from README.md and CHANGELOG.md (<!-- include: ... -->), and
# examples/notebooks/*.ipynb as pages (their code; PCM_DOCS_EXECUTE=1 adds the outputs).
hooks:
  - docs_hooks.py
validation:
  # Every relative link must name a page or file in docs/, and every #anchor one of its
  # headings; links to files outside docs/ (README.md, examples/) are written as code.
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  # A page in docs/ that the nav below leaves out is an error too.
  nav:
    omitted_files: warn
markdown_extensions:
  - toc:
      permalink: true
  - admonition
  - tables
  - fenced_code
  - pymdownx.superfences
  - pymdownx.highlight:
      use_pygments: true
plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            # The docstrings are plain prose (reST roles such as :func:`x` stay text), not
            # Google or NumPy sections: no section parsing, so none can fail to parse.
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: public
            show_if_no_docstring: true
            show_submodules: false
            heading_level: 1
nav:
  - Home: index.md
  - User guide:
      - Install and quick start: install.md
      - Command line: cli.md
      - Design files: design-files.md
      - Conventions (units, frames, rotations): conventions.md
      - Python API tour: python-api.md
      - JSON output: json.md
      - Poses, rotations and meshes: formats.md
      - Troubleshooting: troubleshooting.md
  - Analyses:
      - Sensing: sensing.md
      - Calibration: calibration.md
      - Design studies: studies.md
      - Dynamics and the live view: dynamics.md
      - The robotics viewer (viser): viewer.md
  - Background:
      - The paper reproduced: paper.md
      - Performance: performance.md
      - Architecture: architecture.md
      - Changelog: changelog.md
  # Notebooks: docs_hooks.py adds the section here, one page per
  # examples/notebooks/*.ipynb (PCM_DOCS_EXECUTE=1 runs them first, to show outputs).
  - API reference:
      - pcm: api/pcm.md
      - pcm.model:
          - design: api/pcm.model.design.md
          - rod: api/pcm.model.rod.md
          - so3: api/pcm.model.so3.md
      - pcm.solver:
          - statics: api/pcm.solver.statics.md
          - results: api/pcm.solver.results.md
          - batch: api/pcm.solver.batch.md
          - verdicts: api/pcm.solver.verdicts.md
          - strain: api/pcm.solver.strain.md
          - tracking: api/pcm.solver.tracking.md
          - modes: api/pcm.solver.modes.md
          - dynamics: api/pcm.solver.dynamics.md
      - pcm.analysis:
          - sensitivity: api/pcm.analysis.sensitivity.md
          - stability: api/pcm.analysis.stability.md
          - loading: api/pcm.analysis.loading.md
          - continuation: api/pcm.analysis.continuation.md
          - workspace: api/pcm.analysis.workspace.md
          - sweep: api/pcm.analysis.sweep.md
          - reference: api/pcm.analysis.reference.md
          - sensing: api/pcm.analysis.sensing.md
          - calibration: api/pcm.analysis.calibration.md
          - study: api/pcm.analysis.study.md
      - pcm.app:
          - plot: api/pcm.app.plot.md
          - mesh: api/pcm.app.mesh.md
          - viewer: api/pcm.app.viewer.md
