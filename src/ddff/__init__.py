"""ddff: data-driven additive feedforward tuning for fast, precise positioning.

Implements Yamaguchi, Sato, Maeda, *Direct Data-Driven Control-Based Additive
Feedforward Compensation for Fast and Precise Positioning Control*.

API index
---------
Systems
    DiscreteTF, DelayedSystem, as_discrete_tf, split_dead_time
Plant model, eq. (1)
    ModalPlant, Mode, thiran, dead_time_filter
Feedback controller C(z)
    PID, Notch, FeedbackDesign, default_feedback, loop_margins, LoopMargins
Model-based deadbeat FF, Sect. II-D
    deadbeat_ff, DeadbeatFF, Band, DEFAULT_SHAPING_BANDS, min_settling_samples
Conditions and metrics, Sect. II-B, Tables I, III, IV
    Condition, CONDITIONS, get_condition, PAPER_TABLE4, PaperResult,
    evaluate_positioning, PositioningMetrics, window_rms, settling_time,
    peak_error_after, SETTLING_BAND_RAD
Data-driven additive FF, Sect. III
    design_additive_ff, AdditiveFFDesign, design_additive_ff_batch, BatchDesign,
    fir_basis, difference_basis, custom_basis, Basis
Digital twin and the loop of Fig. 3
    GalvoTwin, TwinParams, twin_deviations, simulate_loop, LoopRun, closed_loop_ss
The experiment, Sect. IV
    run_experiment, ExperimentSettings, ConditionResult
Identification (Fig. 2, ref. [18])
    FRFData, measure_frf, multisine, read_frf, write_frf, fit_modal, identify_twin,
    IdentificationResult, vector_fit, VectorFit
A real machine: config, data, coefficients
    load_config, AxisConfig, load_run, save_run, MeasuredRun, load_fa, FAFile
Errors (all subclass ValueError)
    DDFFInputError, SampleTimeError, UnstableLoopError, RankDeficientError, ConfigError
"""

from .additive import AdditiveFFDesign, design_additive_ff
from .basis import Basis, custom_basis, difference_basis, fir_basis
from .batch import BatchDesign, design_additive_ff_batch
from .config import AxisConfig, load_config
from .data import MeasuredRun, load_run, save_run
from .deadbeat import DEFAULT_SHAPING_BANDS, Band, DeadbeatFF, deadbeat_ff, min_settling_samples
from .errors import ConfigError, DDFFInputError, RankDeficientError, SampleTimeError, UnstableLoopError
from .experiment import ConditionResult, ExperimentSettings, run_experiment
from .fafile import FAFile, load_fa
from .feedback import PID, FeedbackDesign, LoopMargins, Notch, default_feedback, loop_margins
from .frf import FRFData, measure_frf, multisine, read_frf, write_frf
from .identify import IdentificationResult, fit_modal, identify_twin
from .loop import LoopRun, closed_loop_ss, simulate_loop
from .metrics import SETTLING_BAND_RAD, PositioningMetrics, peak_error_after, settling_time, window_rms
from .metrics import evaluate as evaluate_positioning
from .plant import ModalPlant, Mode, dead_time_filter, thiran
from .scenarios import CONDITIONS, PAPER_TABLE4, Condition, PaperResult, get_condition
from .systems import DelayedSystem, DiscreteTF, as_discrete_tf, split_dead_time
from .twin import GalvoTwin, TwinParams, twin_deviations
from .vectfit import VectorFit, vector_fit

__version__ = "0.1.0"

__all__ = [
    "BatchDesign",
    "design_additive_ff_batch",
    "FRFData",
    "IdentificationResult",
    "VectorFit",
    "fit_modal",
    "identify_twin",
    "measure_frf",
    "multisine",
    "read_frf",
    "vector_fit",
    "write_frf",
    "AxisConfig",
    "ConditionResult",
    "ExperimentSettings",
    "FAFile",
    "GalvoTwin",
    "LoopRun",
    "MeasuredRun",
    "TwinParams",
    "closed_loop_ss",
    "load_config",
    "load_fa",
    "load_run",
    "run_experiment",
    "save_run",
    "simulate_loop",
    "twin_deviations",
    "AdditiveFFDesign",
    "Band",
    "Basis",
    "CONDITIONS",
    "Condition",
    "ConfigError",
    "DDFFInputError",
    "DEFAULT_SHAPING_BANDS",
    "DeadbeatFF",
    "DelayedSystem",
    "DiscreteTF",
    "FeedbackDesign",
    "LoopMargins",
    "ModalPlant",
    "Mode",
    "Notch",
    "PAPER_TABLE4",
    "PID",
    "PaperResult",
    "PositioningMetrics",
    "RankDeficientError",
    "SETTLING_BAND_RAD",
    "SampleTimeError",
    "UnstableLoopError",
    "as_discrete_tf",
    "custom_basis",
    "dead_time_filter",
    "deadbeat_ff",
    "default_feedback",
    "design_additive_ff",
    "difference_basis",
    "evaluate_positioning",
    "fir_basis",
    "get_condition",
    "loop_margins",
    "min_settling_samples",
    "peak_error_after",
    "settling_time",
    "split_dead_time",
    "thiran",
    "window_rms",
    "__version__",
]
