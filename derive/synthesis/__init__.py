"""Closed-loop analysis and gain synthesis.

Consumes: a validated :class:`~derive.params.Params` and the model's CasADi functions
(the same ones that are generated: ``triad_forward_dynamics``, ``triad_lambda``,
``tsa_string_length``, ``tsa_transmission``, ``triad_controller_model``).
Produces: the discrete-time linearisation of plant + controller at the control rate
(``closed_loop``), the stability certificate written as ``OUT/stability.json``
(``certificate``) and, for ``control.gains = "auto"``, the synthesized gains (``tuning``).
It never imports the validation harness.

One direction (tests/test_architecture.py, SYNTHESIS_LAYERS): the linear model (``loop_types``,
``loop_functions``, ``closed_loop``), the evaluator on it (``criteria``) and where it looks
(``operating``: the grid inside the joint's reach), the reasons of a refusal (``refusal``), then the
search (``tuning``) and the reports of the evaluator's numbers (``certificate``, ``coupled``), neither
calling the other, then the arm's search (``arm_gains``) and the entry points (``resolve``, ``pin``).
"""
