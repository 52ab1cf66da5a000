"""The paper's numbers, in one place and in SI units (plain values, no ddff objects).

Everything ddff takes from Yamaguchi, Sato & Maeda -- or had to estimate because the
paper does not print it -- lives here, and every other module builds its defaults from
these values: the plant model (:class:`ddff.ModalPlant`), the default feedback
(:class:`ddff.FeedbackDesign`), the conditions C1-C3 (:data:`ddff.CONDITIONS`), the
settling band, the order of F_a, Table IV, and the ``ddff init`` template (tested
against this module). Why each value is what it is: ``docs/paper-notes.md``.
"""

from __future__ import annotations

from types import MappingProxyType

__all__ = [
    "SAMPLE_TIME_S",
    "TABLE2_PLANT",
    "TABLE2_MODES",
    "DEFAULT_PID",
    "DEFAULT_NOTCHES",
    "DEFAULT_PID_PREWARP_HZ",
    "CONDITIONS_TABLE1",
    "WINDOW_LENGTH_SAMPLES",
    "SETTLING_BAND_RAD",
    "FIR_ORDER",
    "TABLE4",
    "TABLE4_COLUMNS",
]

#: Control period T_s of the DSP, s (Sect. IV).
SAMPLE_TIME_S = 20e-6

#: Table II, rigid body and dead time of eq. (1): K_sa in N m/V, J in kg m^2, L in s.
TABLE2_PLANT = MappingProxyType({"ksa_nm_per_v": 3.00e-3, "inertia_kgm2": 1.62e-6, "dead_time_s": 29.49e-6})

#: Table II, vibration modes of eq. (1): (freq_hz, damping, coefficient). k_1 = 0.40,
#: not the 6.40 the extracted text also shows (docs/paper-notes.md, "Table II").
TABLE2_MODES = ((2925.0, 6.77e-3, 0.40), (6053.0, 8.23e-3, -1.54))

#: The default PID of C(z) (the paper gives the structure, not the values): kp in V/rad,
#: corners in Hz (docs/feedback.md).
DEFAULT_PID = MappingProxyType(
    {"kp": 5000.0, "integral_hz": 100.0, "derivative_hz": 250.0, "derivative_filter_hz": 3000.0}
)

#: The default notches of C(z), one per mode of Table II: centre, depth, width.
DEFAULT_NOTCHES = (
    MappingProxyType({"freq_hz": 2925.0, "depth_db": 20.0, "width_hz": 800.0}),
    MappingProxyType({"freq_hz": 6053.0, "depth_db": 20.0, "width_hz": 800.0}),
)

#: Prewarping frequency of the default PID's Tustin map, Hz (near the crossover).
DEFAULT_PID_PREWARP_HZ = 1000.0

#: Table I (not printed; estimated): condition -> (stroke in rad, target settling time in
#: samples of T_s). The settling times follow from the quoted response frequencies; the
#: strokes are estimates (docs/paper-notes.md, "Conditions").
CONDITIONS_TABLE1 = MappingProxyType({"C1": (0.5e-3, 24), "C2": (1.0e-3, 32), "C3": (2.0e-3, 36)})

#: Table III (not printed; derived): the window runs from the target settling time
#: M_st to M_ed = M_st + 100 samples (2 ms at 20 us).
WINDOW_LENGTH_SAMPLES = 100

#: Settling band of the specification, +-13.2 urad (Sect. II-B).
SETTLING_BAND_RAD = 13.2e-6

#: Order N of the FIR additive feedforward, eq. (21): N + 1 = 8 taps.
FIR_ORDER = 7

#: Names of the values of each :data:`TABLE4` row, in order.
TABLE4_COLUMNS = ("rms_motor_rad", "rms_mirror_rad", "settling_motor_s", "settling_mirror_s")

#: Table IV (the real galvano scanner): (condition, with F_a) -> RMS motor, RMS mirror
#: in rad over the window, settling time motor, mirror in s from t = 0.
TABLE4 = MappingProxyType(
    {
        ("C1", False): (8.84e-6, 8.65e-6, 0.98e-3, 0.90e-3),
        ("C1", True): (3.49e-6, 3.92e-6, 0.42e-3, 0.44e-3),
        ("C2", False): (5.27e-6, 6.06e-6, 0.90e-3, 0.94e-3),
        ("C2", True): (2.24e-6, 3.08e-6, 0.60e-3, 0.62e-3),
        ("C3", False): (10.20e-6, 11.20e-6, 1.14e-3, 1.14e-3),
        ("C3", True): (2.60e-6, 3.13e-6, 0.70e-3, 0.70e-3),
    }
)
