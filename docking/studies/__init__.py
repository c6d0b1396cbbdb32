"""Studies built on the engine: what runs many dockings or differentiates one.

- Monte Carlo: :mod:`~docking.studies.sweep` (``docking sweep``), its
  :mod:`~docking.studies.dispersions`, the :mod:`~docking.studies.pool` it runs
  in, :mod:`~docking.studies.sweep_records` (a batch of cases -> records) and
  :mod:`~docking.studies.records_file` (records on disk);
- exact derivatives: :mod:`~docking.studies.sensitivities` (``sensitivity``),
  :mod:`~docking.studies.derivatives` (the variational and adjoint runs) and
  :mod:`~docking.studies.sensitivity_result`;
- :mod:`~docking.studies.covariance`: linear covariance (``lincov``);
- optimal maneuvers: :mod:`~docking.studies.optimize` and
  :mod:`~docking.studies.optimization_result`.
"""
