"""What the user reads and writes.

- the scenario: :mod:`~docking.io.schema` (one row per key),
  :mod:`~docking.io.specs`, :mod:`~docking.io.scenario_dict` (the parser),
  :mod:`~docking.io.scenario_files` (built-ins, TOML),
  :mod:`~docking.io.scenario_compliant` (the compliant contact's checks) and
  :mod:`~docking.io.scenario` (``Scenario``, ``load_scenario``);
- what a run reports: :mod:`~docking.io.report` (port loads, peaks, limits),
  :mod:`~docking.io.capture_report` (the compliant contact's ``capture``),
  :mod:`~docking.io.summary`, :mod:`~docking.io.plots`,
  :mod:`~docking.io.capture_plots`, :mod:`~docking.io.sweep_plots`,
  :mod:`~docking.io.latex`;
- :mod:`~docking.io.toml_writer`, :mod:`~docking.io.paths` (output paths,
  atomic writes) and :mod:`~docking.io.cli` (the ``docking`` command).
"""
