"""The docking engine and the generated code it runs.

- :mod:`~docking.engine.loader`: the generated CasADi functions and their ports
  (name, shape, description, unit and frame, as derive emits them);
- :mod:`~docking.engine.batch`: batched evaluation of one generated function;
- :mod:`~docking.engine.compiled`: compiling and loading C (CasADi's code
  generator for the engine, the committed lane kernels of ``generated/c/``);
- :mod:`~docking.engine.core`: the structure and the layout of p;
- :mod:`~docking.engine.build`: the whole docking as one differentiable function;
- :mod:`~docking.engine.evaluate`: batches, closed forms and result records;
- :mod:`~docking.engine.api`: all of the above in one namespace
  (``from docking.engine import api as engine``), and the tables of ``docs/engine.md``.
"""
