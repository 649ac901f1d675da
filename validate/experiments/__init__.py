"""The experiments: the paper's scenarios and the studies beyond it, run on the loop.

Consumes: parameter files (``params/``) and :mod:`validate.loop`.
Produces: metrics dicts and logs for the report: ``scenarios`` (Table III and the setpoints),
``runner`` (one scenario, the f_min sweep, auto gains), ``faults``, ``feedforward_study``,
``design`` (Section V-A/B curves), ``firmware`` (the QEMU Cortex-M4F check), ``fmu_cosim``.
"""
