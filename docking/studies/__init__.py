"""Studies built on the engine: Monte Carlo sweeps and their dispersions,
sensitivities, linear covariance and optimal maneuvers."""
