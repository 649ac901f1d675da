"""make prove: Frama-C's EVA on the generated controller bundle, every variant (output mode x feature x
precision), for an unbounded loop of steps with inputs over ranges derived from the parameter file, and
again with every input possibly NaN or +-inf. build/prove/report.md; one verdict line per variant.

Consumes: a parameter file (the input ranges) and the bundles ``derive generate`` writes for each variant.
Produces: the EVA drivers (templates/prove/), Frama-C's results per variant, build/prove/report.md.

A sound analysis shows that no input in the ranges makes the step do a run-time error (an out-of-bounds
access, an uninitialized read, an integer overflow, a non-finite float), where the fuzz tests show it for
the inputs they tried."""
