"""The seed paper's published numbers, in one place (docs/method.md §4).

Zou, Wang, Ren & Zhu, *Two-position initial alignment method for redundant rotating inertial
navigation system*, Infrared and Laser Engineering 52(1), 2023. Values are as printed (in the
paper's units, named in each constant); where the paper could not be read the project's
reconstruction is used and docs/method.md says so. Nothing here depends on the rest of the
package.
"""

from __future__ import annotations

__all__ = [
    "TAB2_GROUPS_DEG", "TAB3_ESTIMATES", "TAB3_ESTIMATES_UG", "TAB4_POSITIONS_DEG",
    "ACCEL_BIAS_1E4G", "GYRO_BIAS_DPH", "ACCEL_NOISE_G", "GYRO_NOISE_DPH", "GRAVITY_MPS2",
    "EARTH_RATE_DPH", "LATITUDE_DEG", "DWELL_S", "IMU_RATE_HZ", "CLAIMS",
]

#: Tab. 2: the position pairs of the three groups, (roll, pitch, heading) deg. Group 1's
#: second position is read as in Tab. 4 ([20, -65, 80]): it reproduces Tab. 3 best.
TAB2_GROUPS_DEG = {
    1: ((30.0, 75.0, 90.0), (20.0, -65.0, 80.0)),
    2: ((0.0, 0.0, 0.0), (0.0, 5.0, 90.0)),
    3: ((0.0, 0.0, 0.0), (90.0, 0.0, 90.0)),
}

#: Tab. 3: the paper's bias estimates per group, accelerometers in 1e-4 g, gyros in deg/h.
TAB3_ESTIMATES = {
    1: ((1.0196, 2.0019, 2.9995, 3.9970), (0.0100, 0.0202, 0.0299, 0.0399)),
    2: ((1.0010, 2.0061, 3.0023, 3.9937), (0.0100, 0.0202, 0.0297, 0.0401)),
    3: ((1.0005, 2.0029, 2.8358, 4.1755), (0.0099, 0.0201, 0.0296, 0.0404)),
}

#: Tab. 3 with the accelerometers in µg (1e-4 g = 100 µg), the unit of every report here.
TAB3_ESTIMATES_UG = {
    1: ((101.96, 200.19, 299.95, 399.70), (0.0100, 0.0202, 0.0299, 0.0399)),
    2: ((100.10, 200.61, 300.23, 399.37), (0.0100, 0.0202, 0.0297, 0.0401)),
    3: ((100.05, 200.29, 283.58, 417.55), (0.0099, 0.0201, 0.0296, 0.0404)),
}

#: Tab. 4: the alignment test positions, (roll, pitch, heading) deg.
TAB4_POSITIONS_DEG = (
    (30.0, 75.0, 90.0), (20.0, -65.0, 80.0), (0.0, 0.0, 0.0), (160.0, 20.0, 80.0),
    (0.0, 5.0, 90.0), (90.0, 0.0, 90.0), (20.0, 80.0, 80.0), (0.0, 0.0, 90.0),
)

#: The simulated biases: accelerometers [1, 2, 3, 4] x 1e-4 g, gyros in deg/h.
ACCEL_BIAS_1E4G = (1.0, 2.0, 3.0, 4.0)
#: The simulated gyro biases [1, 2, 3, 4] x 0.01 deg/h.
GYRO_BIAS_DPH = (0.01, 0.02, 0.03, 0.04)
#: White noise, read as the per-sample standard deviation at the IMU rate: g and deg/h.
ACCEL_NOISE_G = 5e-6
#: Gyro white noise, deg/h per sample at the IMU rate.
GYRO_NOISE_DPH = 5e-3
#: The site: g (m/s^2), the Earth rate (deg/h), the latitude (deg).
GRAVITY_MPS2 = 9.8
#: The site's Earth rate, deg/h.
EARTH_RATE_DPH = 15.041
#: The site's latitude, deg.
LATITUDE_DEG = 40.0
#: Data per position, s; the IMU rate is not stated: 100 Hz is the project's assumption.
DWELL_S = 60.0
#: The IMU output rate, Hz (the project's assumption: the paper does not state it).
IMU_RATE_HZ = 100.0

#: The paper's claims (its simulation and its abstract).
CLAIMS = {
    "gyro_within_pct": 4.0,
    "accel_basically_within_pct": 2.0,
    "alignment_factor_min": 10.0,
    "experiment_heading_factor": 100.0,
}
