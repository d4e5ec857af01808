"""Systematic calibration of single-axis sensors on a gimbal: arrays in, arrays out.

The model (:mod:`~rrins_mj.estimation.calib.model`: per sensor a scale factor, two
misalignment angles, a bias and, for the accelerometers, optionally a quadratic
coefficient), its input (:class:`CalibData`: stop means, encoder attitudes, the slews' gyro
increments), the noise (:mod:`~rrins_mj.estimation.calib.noise`), the encoder-aided
maximum-likelihood estimator at the Cramér-Rao bound (:func:`calibrate`), the Kalman filter for
logs without encoder angles (:func:`calibrate_kf`), what a schedule can
see (:mod:`~rrins_mj.estimation.calib.observability`) and the quantities that do not depend
on the choice of body frame (:mod:`~rrins_mj.estimation.calib.frame`). docs/method.md §11.
"""

from rrins_mj.estimation.calib.data import CalibData
from rrins_mj.estimation.calib.estimate import CalibOptions, Calibration, calibrate
from rrins_mj.estimation.calib.kf import KalmanCalibOptions, KalmanCalibration, calibrate_kf
from rrins_mj.estimation.calib.model import CalibParams, ParamLayout, misalignment_basis
from rrins_mj.estimation.calib.observability import check_calibration, fisher_information

__all__ = ["CalibData", "CalibOptions", "CalibParams", "Calibration", "KalmanCalibOptions",
           "KalmanCalibration", "ParamLayout", "calibrate", "calibrate_kf", "check_calibration",
           "fisher_information", "misalignment_basis"]
