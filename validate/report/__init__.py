"""The report: figures with units and the HTML page people open.

Consumes: metrics and logs from :mod:`validate.experiments`.
Produces: ``report/*.png``, ``report/metrics.json`` and ``report/index.html`` (``page``).
"""
