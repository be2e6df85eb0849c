site_name: quadfmu
site_description: A quadcopter FMI 2.0 Co-Simulation FMU (Coleman 2022, corrected) with a MAVLink front end
repo_url: https://github.com/quadfmu/quadfmu
strict: true
theme:
  name: material
  features: [navigation.sections, content.code.copy]
hooks:
  - docs/hooks.py          # generates the variable tables from the code
exclude_docs: |
  hooks.py
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
  - pymdownx.snippets:      # includes files of the repository: examples/, benchmarks/results.md
      base_path: [.]
      check_paths: true
# One line per page: add yours where it belongs.
nav:
  - Home: index.md
  - The model and its errata: model.md
  - quad.fmu: fmu.md
  - Scenarios and sweeps: scenarios.md
  - MAVLink and ground stations: mavlink.md
  - Gateway and co-simulation: gateway.md
  - Real autopilots (PX4, ArduPilot): autopilots.md
  - Campaigns of missions on Dask: campaigns.md
  - "quad_native.fmu: the model in C": native.md
  - "Air: drag, wind, turbulence, ground effect": air.md
  - "Bad input: limits and promises": robustness.md
  - Python API: api.md
  - Benchmarks: benchmarks.md
  - Development: development.md
