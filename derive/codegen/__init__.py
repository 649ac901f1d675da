"""Leaf helpers of code generation, shared by every output target.

Consumes: nothing of the package beyond its version string.
Produces: the run's options (:mod:`.config`), the "generated, do not edit" stamp
(:mod:`.stamp`), the Jinja environment and its renderer (:mod:`.jinja_env`), C
literals and CasADi-C post-processing (:mod:`.c_literals`) and the one home of the
compiler flags (:mod:`.toolchain`). None of these modules imports another part of
``derive``: context builders import them, the generate step imports the builders.
"""
