"""Deprecated names kept for one release (private).

Each old public name calls :func:`warn_renamed`, which issues a
:class:`DeprecationWarning` naming the new spelling, and then does exactly what the
new name does.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

#: The release in which the deprecated names are removed.
REMOVED_IN = "0.3"


def warn_renamed(old: str, new: str, *, stacklevel: int = 3) -> None:
    """Warn that ``old`` is deprecated in favour of ``new``."""
    warnings.warn(
        f"{old} is deprecated and will be removed in ddff {REMOVED_IN}; use {new}",
        DeprecationWarning,
        stacklevel=stacklevel,
    )


def renamed_function(old: str, new_func: F, new: str) -> F:
    """A function ``old`` that warns and calls ``new_func`` (spelled ``new`` in the message)."""

    @functools.wraps(new_func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        warn_renamed(old, new)
        return new_func(*args, **kwargs)

    wrapper.__name__ = old.rsplit(".", 1)[-1]
    wrapper.__doc__ = f"Deprecated alias of :func:`{new}` (removed in ddff {REMOVED_IN})."
    return wrapper  # type: ignore[return-value]


def renamed_keyword(old: str, new: str) -> Callable[[F], F]:
    """Decorator: a call passing the keyword ``old`` warns and passes it as ``new``."""

    def deco(func: F) -> F:
        @functools.wraps(func)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            if old in kwargs:
                warn_renamed(f"{func.__name__}({old}=...)", f"{func.__name__}({new}=...)")
                kwargs[new] = kwargs.pop(old)
            return func(*args, **kwargs)

        return wrapper  # type: ignore[return-value]

    return deco
