"""The project's own mutation run (``make mutants``, ``make mutants-quick``): a curated list of deliberate
faults (catalog.py), each applied alone in a scratch copy of the tree, with ``generated/`` regenerated when
the generator changed, and the tests that must catch it run there (runner.py). A survivor fails the run.
"""
