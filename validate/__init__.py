"""Validation harness: the generated C in closed loop, compared with the paper."""
