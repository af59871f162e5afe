"""The trained controller off the simulator: C99, MicroPython and JSON exports.

Imports ``proleg.control`` only (numpy, no simulator):

- ``model``: the deterministic controller's constants, what the export covers (the rest
  is refused, naming the option), the ``proleg.control`` reference it must equal;
- ``c_target``: a C99 header and source (double or float);
- ``micropython_target``: one module that imports only ``math``;
- ``json_target``: weights, constants, the step and test vectors;
- ``targets``: ``proleg export``'s targets and writing their files.
"""
