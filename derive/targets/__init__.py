"""Output targets, one module or folder each, each with its context and an explicit list of
(template, output) pairs; the ones ``derive generate`` writes are described by a
:class:`~.target.Target` each and listed in :mod:`.registry` (README.md: how to add one):

- :mod:`.bundle`: ``OUT/c/``, the firmware bundle (the model functions the controller calls,
  the controller, its config, build files and README); measuring its footprint is a step
  after rendering (:mod:`.bundle.footprint`);
- :mod:`.plant`: ``OUT/plant/``, the host-side plant (physics header and the plant's and
  design curves' CasADi C);
- :mod:`.python_loader`: ``OUT/python/``, the CasADi functions for Python;
- :mod:`.fmu`: FMI 2.0 co-simulation FMUs of the controller and the plant;
- :mod:`.engines`: MJCF (MuJoCo) and URDF (ROS, Pinocchio) of the rigid joint, from the numbers of
  :mod:`.rigid_body`.

Consumes: a resolved parameter set, the CasADi functions (``derive.functions``) and the
leaf helpers of ``derive.codegen``. Produces: files in a staging folder; the generate step
(``derive.generate``) moves them into place.
"""
