"""One wording per failure: the messages that several modules report for the same code.

Plain functions returning a ``str``; callers add where the failure is (``"segment 2: "``,
``"target 3 ...: "``). Numbers are written with ``repr`` (exact round trip). The CLI shows
these texts unchanged in its JSON ``error.message``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

T = TypeVar("T")

__all__ = [
    "Deferred",
    "deferred_message",
    "joint_limit",
    "nonpositive_rest_length",
    "q0_in_collision",
    "singular_control",
    "start_beyond_joint_limit",
    "transition_infeasible",
]


class Deferred:
    """A batch's per-element messages, formatted on first access.

    Formatting one failure's message costs a few microseconds (its numbers at 17 digits), more
    than solving it (a linearized step is ~0.3 us): a batch whose elements mostly fail would
    spend nearly all its time writing texts nobody may read, and 10^8 of them would not fit in
    memory (issue 9). ``build()`` returns the messages (an object ndarray of ``str``); it must
    read only values of its own (copies taken when the result was made), never arrays the
    caller can still change.
    """

    __slots__ = ("build",)

    def __init__(self, build: Callable[[], Any]) -> None:
        self.build = build


class _DeferredField:
    """Descriptor of a frozen result dataclass's ``message`` field (installed by
    :func:`deferred_message`): the value given is stored as it is; a :class:`Deferred` is
    built on first read and its messages kept from then on."""

    def __init__(self, name: str) -> None:
        self._slot = "_" + name + "_value"

    def __get__(self, obj: Any, objtype: type | None = None) -> Any:
        if obj is None:
            return self
        value = obj.__dict__[self._slot]
        if isinstance(value, Deferred):
            value = value.build()
            obj.__dict__[self._slot] = value
        return value

    def __set__(self, obj: Any, value: Any) -> None:
        # a frozen dataclass's __init__ sets its fields with object.__setattr__, which comes
        # here; the class's own __setattr__ still refuses any later assignment
        obj.__dict__[self._slot] = value


def deferred_message(cls: type[T]) -> type[T]:
    """Class decorator, above ``@dataclass``: the ``message`` field of ``cls`` accepts a
    :class:`Deferred` (formatted on first read). The field stays a field as any other (in
    ``__init__``, ``fields``, ``repr``, ``==``, ``replace``), each read gives the messages."""
    setattr(cls, "message", _DeferredField("message"))  # noqa: B010 (mypy cannot type it)
    return cls


def joint_limit(q: float, limit: float) -> str:
    """``joint_limits`` of a requested angle: ``q`` at or beyond ``|q| < limit`` (rad)."""
    return f"q = {float(q)!r} rad is at or beyond the joint limit |q| < {float(limit)!r} rad"


def q0_in_collision(q0, names, clearance: float) -> str:
    """``collision`` of a start configuration: q0 (n,) violates the obstacle constraints
    ``names`` (``obstacle:j``, ``self_collision``) with the clearance ``clearance``."""
    return (
        f"q0 = {[float(x) for x in q0]!r} is in collision: {', '.join(names)} "
        f"(clearance {float(clearance)!r})"
    )


def start_beyond_joint_limit(name: str, q: float, limit: float) -> str:
    """``joint_limits`` of a start configuration: the joint ``name`` (e.g. ``"q0[1]"``) at
    ``q`` is at or beyond its limit ``limit`` (rad)."""
    return f"{name} = {float(q)!r} rad is at or beyond the joint limit {float(limit)!r} rad"


def singular_control(q: float) -> str:
    """``singular_control``: ``dM/dDelta = 0`` at ``q`` (rad), so Delta cannot set the angle."""
    return f"dM/dDelta = 0 at q = {float(q)!r} rad, Delta cannot hold the angle"


def nonpositive_rest_length(rest, q: float, torque: float, torque_name: str = "tau") -> str:
    """``nonpositive_rest_length``: the rest lengths ``rest`` (two numbers) of the control law
    at ``q`` (rad) under the external torque ``torque`` (named ``torque_name``, ``"tau"`` in a
    chain, ``"m_ext"`` for one segment) are not all positive."""
    r = [float(x) for x in rest]
    return (
        f"rest lengths {r!r} (q = {float(q)!r} rad, {torque_name} = {float(torque)!r}) are not "
        "all positive"
    )


def transition_infeasible(fraction: float, reason: str) -> str:
    """``transition_infeasible``: the quasi-static transition stops at ``fraction`` (0 .. 1) of
    the straight joint-space segment from q0 to the solution, for ``reason``."""
    return f"quasi-static transition stops at fraction {float(fraction)!r} of the way: {reason}"
