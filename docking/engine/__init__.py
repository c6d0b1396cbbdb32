"""The docking engine and the generated code it runs.

- :mod:`~docking.engine.loader`: the generated CasADi functions and their ports;
- :mod:`~docking.engine.batch`: batched evaluation of one generated function;
- :mod:`~docking.engine.compiled`: compiling and loading the C that derive emits;
- :mod:`~docking.engine.core`: the whole docking as one differentiable function
  (structure, layout, build, evaluate).
"""
