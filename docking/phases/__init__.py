"""The three phases of the paper and the pipeline that chains them.

- :mod:`~docking.phases.contact`: initial contact, Eqs. (1)-(10) and the appendix;
  :mod:`~docking.phases.impact` (with :mod:`~docking.phases.impact_integration`):
  the physical point impact, Stronge's restitution with Coulomb friction;
- :mod:`~docking.phases.compliant` (with
  :mod:`~docking.phases.compliant_equations`, :mod:`~docking.phases.compliant_integration`,
  :mod:`~docking.phases.compliant_dense`, :mod:`~docking.phases.compliant_tableau`):
  the compliant contact before capture, free flight and bumps;
- :mod:`~docking.phases.profiles` (with :mod:`~docking.phases.bezier`),
  :mod:`~docking.phases.forces`, :mod:`~docking.phases.maneuver`: the
  continuous maneuver, Eqs. (11)-(22);
- :mod:`~docking.phases.latch`: latching, Eqs. (23)-(33);
- :mod:`~docking.phases.simulate`: one scenario through all three.
"""
