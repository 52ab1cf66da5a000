"""Many additive-FF designs in one call: :func:`design_additive_ff_batch`.

The implementation lives in :mod:`ddff.additive` (one design path for one run or many);
this module keeps the names importable from ``ddff.batch``.
"""

from .additive import BatchDesign, design_additive_ff_batch

__all__ = ["BatchDesign", "design_additive_ff_batch"]
