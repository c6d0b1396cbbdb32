"""What a docking is made of: vehicles, rotations, results and the validation
of inputs.

- :mod:`~docking.model.validate`: ``InputError`` and the input checks;
- :mod:`~docking.model.vehicle`: ``Vehicle`` and ``inertia_tensor``;
- :mod:`~docking.model.rotations`: every rotation helper, for numpy and CasADi;
- :mod:`~docking.model.results`: the records the three phases return;
- :mod:`~docking.model.compliant_result`: the compliant contact's capture record.

Nothing here imports another subpackage, except the generated quaternion
DCM (:mod:`docking.engine.loader`) and the compiled input checks
(:mod:`docking.engine.compiled`).
"""
