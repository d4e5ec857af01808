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
from .fdi import (
    FDI_METHODS,
    FaultReport,
    InvariantIsolation,
    KindReport,
    best_isolating_stop,
    detect_faults,
    detection_probability,
    exclude_sensor,
    invariant_sensitivity,
    isolate_by_invariants,
    parity_residuals,
    parity_threshold,
)
from .inertial import inertial_align
from .kalman import kalman_align
from .moving_align import ALIGN_METHODS, align_log
from .observability import bias_crlb, check_observability, pair_observability
from .strapdown import MovingAlignment

__all__ = [
    "ALIGN_METHODS", "MovingAlignment", "align_log", "inertial_align", "kalman_align",
    "FDI_METHODS", "METHODS", "Alignment", "BiasEstimate", "FaultReport", "InvariantIsolation",
    "KindReport", "align", "alignment_sensitivity", "best_isolating_stop", "bias_crlb",
    "check_observability", "compensation_improvement", "detect_faults", "detection_probability",
    "estimate_biases", "exclude_sensor", "fine_align",
    "invariant_sensitivity", "isolate_by_invariants", "pair_observability",
    "parity_residuals", "parity_threshold", "predicted_alignment_error",
]
