"""Bias estimation, observability and alignment. Arrays in, arrays out: no MuJoCo here."""

from .alignment import Alignment, align, predicted_alignment_error
from .bias import METHODS, BiasEstimate, estimate_biases
from .observability import bias_crlb, check_observability, pair_observability

__all__ = ["METHODS", "Alignment", "BiasEstimate", "align", "bias_crlb", "check_observability",
           "estimate_biases", "pair_observability", "predicted_alignment_error"]
