"""The package's one exception type and the status codes shared by the API, the CLI and JSON.

Invalid input raises :class:`DualTriangleError` (a :class:`ValueError`) carrying a code;
a well-formed request without an acceptable answer is not an exception: solvers return a
result object whose ``status`` is one of the codes below and whose ``success`` is False.
"""

from __future__ import annotations

import math

import numpy as np

#: Every failure code the package reports. Where several apply, checks run in the order
#: input validation, eq. (2) for the parameters, q0 within the limits, reachability and
#: limits, singular Jacobian, control (rest lengths), whole-chain stability, simulation.
STATUS_CODES = (
    "invalid_parameters",
    "unstable_parameters",
    "joint_limits",
    "unreachable",
    "singular_jacobian",
    "singular_control",
    "nonpositive_rest_length",
    "unstable_configuration",
    "simulation_mismatch",
)

OK = "ok"


class DualTriangleError(ValueError):
    """Invalid input: the message names the argument and the bad value.

    Parameters
    ----------
    code : str
        One of :data:`STATUS_CODES` (nearly always ``"invalid_parameters"``).
    message : str
        Human-readable explanation naming the argument and the value.
    """

    def __init__(self, code: str, message: str):
        if code not in STATUS_CODES:
            raise ValueError(f"unknown status code {code!r}")
        super().__init__(message)
        self.code = code
        self.message = message


def invalid(message: str) -> DualTriangleError:
    """Shortcut for an ``invalid_parameters`` error."""
    return DualTriangleError("invalid_parameters", message)


def check_positive_finite(name: str, value) -> float:
    """Return ``value`` as a float, or raise if it is not a positive finite number."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise invalid(f"{name} must be a positive finite number, got {value!r}") from None
    if not math.isfinite(x) or x <= 0.0:
        raise invalid(f"{name} must be a positive finite number, got {value!r}")
    return x


def as_finite_array(name: str, value, *, shape_tail: tuple[int, ...] | None = None) -> np.ndarray:
    """Return ``value`` as a float array, or raise if any entry is not finite.

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : array_like
        The input.
    shape_tail : tuple of int, optional
        Required trailing shape, e.g. ``(2,)`` for points.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise invalid(f"{name} must be numeric, got {value!r}") from None
    if shape_tail is not None:
        k = len(shape_tail)
        if arr.ndim < k or tuple(arr.shape[arr.ndim - k :]) != tuple(shape_tail):
            raise invalid(
                f"{name} must have trailing shape {shape_tail}, "
                f"got shape {arr.shape}: {_short(value)}"
            )
    if not np.all(np.isfinite(arr)):
        raise invalid(f"{name} must be finite, got {_short(value)}")
    return arr


def _short(value) -> str:
    text = repr(value.tolist() if isinstance(value, np.ndarray) else value)
    return text if len(text) <= 120 else text[:117] + "..."
