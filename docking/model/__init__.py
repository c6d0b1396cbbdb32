"""What a docking is made of: vehicles, results and the validation of inputs.

Depends on nothing else in :mod:`docking` except the compiled validation
kernels it may load.
"""
