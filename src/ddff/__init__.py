"""ddff: data-driven additive feedforward tuning for fast, precise positioning."""
from .errors import *  # noqa: F401,F403
from .systems import DiscreteTF, DelayedSystem, as_discrete_tf, split_dead_time  # noqa: F401
from .plant import Mode, ModalPlant, thiran, dead_time_filter  # noqa: F401
__version__ = "0.1.0"
