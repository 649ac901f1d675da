"""The experiments: the paper's scenarios and the studies beyond it, run on the loop.

Consumes: parameter files (``params/``) and :mod:`validate.loop`.
Produces: metrics dicts and logs for the report: ``scenarios`` (Table III and the setpoints, typed by
``scenario_type``), ``runner`` (one scenario, auto gains; its bundles from ``bundles``), ``fmin_study``
(the f_min sweep), ``faults``, ``feedforward_study``, ``design`` (Section V-A/B curves), ``design_sweep``
(the design-space sweep), ``montecarlo``, ``firmware`` (the QEMU Cortex-M4F check), ``fmu_cosim``.
"""
