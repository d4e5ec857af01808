"""Bias estimation, observability and alignment. Arrays in, arrays out: no MuJoCo here."""

from .alignment import (
    Alignment,
    align,
    alignment_sensitivity,
    compensation_improvement,
    fine_align,
    predicted_alignment_error,
)
from .bias import METHODS, BiasEstimate, estimate_biases
from .observability import bias_crlb, check_observability, pair_observability

__all__ = ["METHODS", "Alignment", "BiasEstimate", "align", "alignment_sensitivity", "bias_crlb",
           "check_observability", "compensation_improvement", "estimate_biases", "fine_align",
           "pair_observability", "predicted_alignment_error"]
