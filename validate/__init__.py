"""The validation harness: the generated C in closed loop against a plant with the paper's tables.

Stages, each a folder:

- :mod:`validate.loop`: the simulation loop. Consumes a generated folder (``c/``, ``plant/``);
  produces compiled shared libraries (``clib``), the ctypes binding of the bundle (``binding``),
  the plant's configuration (``plant``), the compiled SIL loop (``sil``, ``csrc/``) and the Python
  reference controller (``reference``).
- :mod:`validate.experiments`: the paper's experiments. Consumes parameter files and the loop;
  produces metrics and logs: scenarios, runner, faults, the feedforward study, design curves,
  the QEMU firmware check, FMU co-simulation.
- :mod:`validate.report`: consumes metrics and logs; produces figures and ``report/index.html``.

It reaches ``derive`` only through generated code, the params loader and documented entry points.
"""

import derive  # noqa: F401,E402 -- first: its one-BLAS-thread setting precedes NumPy
