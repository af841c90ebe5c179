"""A serial chain of dual-triangle segments (paper Sec. III, Fig. 4)."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from . import presets
from .errors import as_finite_array, check_int, check_magnitude, invalid
from .segment import Segment

__all__ = ["Manipulator"]


@dataclass(frozen=True)
class Manipulator:
    """A planar serial chain of ``n >= 1`` dual-triangle segments, base fixed.

    Segment i's distal triangle and segment i+1's proximal triangle form one rigid link of
    length ``b2(i) + b1(i+1)``; the base is segment 1's proximal triangle (base corners on
    x = 0, joint 1 at ``(b1(1), 0)``) and the end-point is the midpoint of the last distal
    triangle's base, ``b2(n)`` beyond joint n.

    Parameters
    ----------
    segments : tuple of Segment
    """

    segments: tuple[Segment, ...]

    def __post_init__(self):
        segs = tuple(self.segments)
        if len(segs) < 1:
            raise invalid("segments must hold at least one Segment, got none")
        for i, s in enumerate(segs):
            if not isinstance(s, Segment):
                raise invalid(f"segments[{i}] must be a Segment, got {s!r}")
        # every segment's lengths and stiffnesses relative to the first segment's scales
        b, k = segs[0].length_scale, segs[0].stiffness_scale
        for i, s in enumerate(segs[1:], start=2):
            for name in ("a1", "b1", "a2", "b2", "L0"):
                check_magnitude(f"segment {i} {name}", getattr(s, name), b, "b (segment 1's b1)")
            for name in ("k1", "k2"):
                check_magnitude(
                    f"segment {i} {name}", getattr(s, name), k, "k (segment 1's (k1 + k2)/2)"
                )
        object.__setattr__(self, "segments", segs)

    @classmethod
    def symmetric(
        cls,
        n_segments: int = presets.N_SEGMENTS,
        a: float = presets.A,
        b: float = presets.B,
        k: float = presets.K,
        L0: float = presets.L0,
    ) -> Manipulator:
        """``n_segments`` equal symmetric segments (the paper's arm for the defaults,
        :mod:`dualtriangle.presets`)."""
        n = check_int("n_segments", n_segments, 1)
        seg = Segment.symmetric(a=a, b=b, k=k, L0=L0)
        return cls(segments=(seg,) * n)

    @property
    def n(self) -> int:
        """Number of segments (joints)."""
        return len(self.segments)

    @property
    def base_offset(self) -> float:
        """x of joint 1: the height b1 of the base triangle."""
        return self.segments[0].b1

    @property
    def length_scale(self) -> float:
        """``b``: b1 of the first segment, the one length unit of tolerances and ranges."""
        return self.segments[0].length_scale

    @property
    def stiffness_scale(self) -> float:
        """``k``: (k1 + k2) / 2 of the first segment."""
        return self.segments[0].stiffness_scale

    @property
    def force_scale(self) -> float:
        """``k b``: the unit of end-point forces in tolerances and accepted ranges."""
        return self.stiffness_scale * self.length_scale

    @property
    def energy_scale(self) -> float:
        """``k b^2``: the unit of energies, torques and Hessian entries."""
        return self.stiffness_scale * self.length_scale**2

    @functools.cached_property
    def link_lengths(self) -> np.ndarray:
        """``l_i``, shape (n,): joint i to joint i+1 (``b2(i) + b1(i+1)``), and ``b2(n)`` last.

        Computed once per arm (the arm is immutable) and read-only: every solver call reads it,
        and for long chains building it was a measurable part of a call.
        """
        s = self.segments
        out = np.array([s[i].b2 + (s[i + 1].b1 if i + 1 < len(s) else 0.0) for i in range(len(s))])
        out.setflags(write=False)
        return out

    @functools.cached_property
    def joint_limits(self) -> np.ndarray:
        """``q_lim`` of every segment, shape (n,) (rad); computed once, read-only."""
        out = np.array([s.joint_limit for s in self.segments])
        out.setflags(write=False)
        return out

    @property
    def reach(self) -> float:
        """Largest distance of the end-point from joint 1 (sum of link lengths)."""
        return float(self.link_lengths.sum())

    @property
    def is_uniform_symmetric(self) -> bool:
        """True when all segments are the same symmetric segment."""
        return self.segments[0].is_symmetric and all(s == self.segments[0] for s in self.segments)

    def straight_pose(self) -> np.ndarray:
        """``q = 0``, shape (n,)."""
        return np.zeros(self.n)

    def check_q(self, name: str, q: ArrayLike) -> np.ndarray:
        """Validate a configuration array of shape ``(..., n)`` (finite, right length)."""
        arr = as_finite_array(name, q)
        if arr.ndim == 0 or arr.shape[-1] != self.n:
            raise invalid(
                f"{name} must have {self.n} joint angles (one per segment), got shape {arr.shape}: "
                f"{np.asarray(q).tolist()!r}"
            )
        return arr

    def within_limits(self, q: ArrayLike) -> np.ndarray:
        """``|q_i| < q_lim_i`` for every joint, shape (...)."""
        return np.all(np.abs(np.asarray(q, dtype=float)) < self.joint_limits, axis=-1)
