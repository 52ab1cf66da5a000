"""ddff: data-driven additive feedforward tuning for fast, precise positioning.

Implements Yamaguchi, Sato, Maeda, *Direct Data-Driven Control-Based Additive
Feedforward Compensation for Fast and Precise Positioning Control*.

API index
---------
Systems
    DiscreteTF, DelayedSystem, as_discrete_tf, split_dead_time
The paper's numbers
    paper (module: Table II, the default controller, C1-C3, Table IV, the band, N)
Plant model, eq. (1)
    ModalPlant, TFPlant, Mode, thiran, dead_time_tf
Feedback controller C(z), the closed loop and its margins
    PID, Notch, LowPass, FeedbackDesign, default_feedback, pid_tf, notch_tf, lowpass_tf,
    closed_loop_poles, closed_loop_ss, SampledPlant, PlantStepper, loop_margins, LoopMargins
Model-based deadbeat FF, Sect. II-D
    deadbeat_ff, DeadbeatFF, Band, DEFAULT_SHAPING_BANDS, min_settling_samples
Conditions and metrics, Sect. II-B, Tables I, III, IV
    Condition, CONDITIONS, get_condition, PAPER_TABLE4, PaperResult,
    evaluate_positioning, PositioningMetrics, window_rms, settling_time,
    peak_error_after, SETTLING_BAND_RAD
Data-driven additive FF, Sect. III
    design_additive_ff, AdditiveFFDesign, design_additive_ff_batch, BatchDesign,
    design_joint, LearningRun, JointDesign, StrokeSchedule (one F_a for many moves),
    fir_basis, difference_basis, custom_basis, Basis,
    FeedforwardStructure, check_structure (any 2-DoF structure)
Digital twin and the loop of Fig. 3
    GalvoTwin, TwinParams, AxisTwin, axis_twin, relative_deviations, simulate_loop, LoopRun
The experiment, Sect. IV
    run_experiment, ExperimentSettings, ConditionResult
Identification (Fig. 2, ref. [18])
    FRFData, measure_frf, multisine, read_frf, write_frf, fit_modal, identify_twin,
    IdentificationResult, vector_fit, VectorFit
The whole reproduction
    reproduce, Reproduction
A real machine: config, data, coefficients
    load_config, AxisConfig, load_run, save_run, MeasuredRun, save_fa, load_fa, FAFile
Errors (all subclass ValueError) and warnings
    DDFFInputError, SampleTimeError, UnstableLoopError, RankDeficientError, ConfigError,
    DataFileError, FAFileError, FRFFileError, CLIError, OutputPathError; DDFFWarning,
    PredictionAccuracyWarning, IdentificationWarning

Deprecated names (kept for one release, each warns): dead_time_filter, twin_deviations.
Vocabulary: ``docs/glossary.md``.
"""

from . import paper
from ._version import __version__
from .additive import (
    AdditiveFFDesign,
    BatchDesign,
    JointDesign,
    LearningRun,
    design_additive_ff,
    design_additive_ff_batch,
    design_joint,
)
from .axis_twin import AxisTwin, axis_twin
from .basis import Basis, custom_basis, difference_basis, fir_basis
from .closedloop import PlantStepper, SampledPlant, closed_loop_poles, closed_loop_ss
from .config import AxisConfig, load_config
from .constrained import DesignLimits
from .data import MeasuredRun, load_run, save_run
from .deadbeat import DEFAULT_SHAPING_BANDS, Band, DeadbeatFF, deadbeat_ff, min_settling_samples
from .errors import (
    CLIError,
    ConfigError,
    DataFileError,
    DataWarning,
    DDFFInputError,
    DDFFWarning,
    FAFileError,
    FRFFileError,
    IdentificationWarning,
    OutputPathError,
    PredictionAccuracyWarning,
    RankDeficientError,
    RunDataError,
    SampleTimeError,
    UnstableLoopError,
)
from .experiment import ConditionResult, ExperimentSettings, run_experiment
from .fafile import FAFile, load_fa, save_fa
from .feedback import PID, FeedbackDesign, LowPass, Notch, default_feedback, lowpass_tf, notch_tf, pid_tf
from .frf import FRFData, measure_frf, multisine, read_frf, write_frf
from .identify import IdentificationResult, fit_modal, identify_twin
from .loop import LoopRun, simulate_loop
from .margins import LoopMargins, loop_margins
from .metrics import SETTLING_BAND_RAD, PositioningMetrics, peak_error_after, settling_time, window_rms
from .metrics import evaluate as evaluate_positioning
from .plant import ModalPlant, Mode, TFPlant, dead_time_filter, dead_time_tf, thiran
from .report import Reproduction, reproduce
from .scenarios import CONDITIONS, PAPER_TABLE4, Condition, PaperResult, get_condition
from .schedule import StrokeSchedule
from .structure import FeedforwardStructure, check_structure
from .systems import DelayedSystem, DiscreteTF, as_discrete_tf, split_dead_time
from .twin import GalvoTwin, TwinParams, relative_deviations, twin_deviations
from .vectfit import VectorFit, vector_fit

__all__ = [
    "BatchDesign",
    "JointDesign",
    "LearningRun",
    "StrokeSchedule",
    "design_joint",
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
    "AxisTwin",
    "DesignLimits",
    "axis_twin",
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
    "relative_deviations",
    "FeedforwardStructure",
    "check_structure",
    "closed_loop_poles",
    "SampledPlant",
    "PlantStepper",
    "pid_tf",
    "notch_tf",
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
    "TFPlant",
    "Mode",
    "Notch",
    "LowPass",
    "lowpass_tf",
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
    "dead_time_tf",
    "save_fa",
    "reproduce",
    "Reproduction",
    "paper",
    "CLIError",
    "DataFileError",
    "FAFileError",
    "FRFFileError",
    "OutputPathError",
    "RunDataError",
    "DDFFWarning",
    "PredictionAccuracyWarning",
    "DataWarning",
    "IdentificationWarning",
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
