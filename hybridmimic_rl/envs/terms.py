"""Term entries: each reward, observation and termination of the env is declared once, in its
config section, as an entry that names its function.

* :class:`RewardTerm` ``(func, weight, params, group)``: ``weight * func(env, **params)`` (times
  the policy dt, Isaac Lab's convention); ``group`` is ``"tracking"`` (BeyondMimic's six tracking
  terms, summed in the training progress line), ``"regularisation"`` or ``"hybrid"`` (the
  HybridMimic physics terms of Sec. III-B, only for the hybrid variants).
* :class:`ObsTerm` ``(func, dim, noise, enabled)``: ``func(env) -> (N, dim)``; the enabled
  entries of a group in declaration order make its frame layout, its uniform noise half-widths
  (Table III) and the deploy metadata.
* :class:`TerminationTerm` ``(func, params)``: ``func(env, **params) -> (N,) bool``, an early
  termination (BeyondMimic).

A config section (``RewardsCfg``, ``PolicyObsCfg``, ``CriticObsCfg``, ``TerminationsCfg``) holds
one field per term (the field name is the term's name) beside its other settings; :func:`terms_of`
lists the entries. Adding a term is one function and one field (docs/INTERFACES.md shows it).
Override a field from the command line with ``env.rewards.grf.weight=0.2`` or
``env.rewards.anchor_pos.params.sigma=0.4``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, TypeVar

REWARD_GROUPS = ("tracking", "regularisation", "hybrid")


@dataclass
class RewardTerm:
    func: Callable[..., Any]
    weight: float
    params: dict[str, Any] = field(default_factory=dict)
    group: str = "tracking"

    def __post_init__(self) -> None:
        if self.group not in REWARD_GROUPS:
            raise ValueError(f"RewardTerm.group must be one of {REWARD_GROUPS}, got {self.group!r}")


@dataclass
class ObsTerm:
    func: Callable[[Any], Any]
    dim: int
    noise: float = 0.0  # half-width of the uniform noise added to the actor group (0: none)
    enabled: bool = True  # False: declared but not in the frame (an opt-in term beyond the paper's)


@dataclass
class TerminationTerm:
    func: Callable[..., Any]
    params: dict[str, Any] = field(default_factory=dict)


T = TypeVar("T")


def terms_of(section: Any, kind: type[T]) -> dict[str, T]:
    """The ``kind`` entries of a config section, ``{field name: entry}`` in declaration order; an
    entry with ``enabled`` False (an opt-in :class:`ObsTerm`) is left out."""
    return {f.name: getattr(section, f.name) for f in dataclasses.fields(section)
            if isinstance(getattr(section, f.name), kind)
            and getattr(getattr(section, f.name), "enabled", True)}  # fmt: skip


def obs_slices(section: Any) -> dict[str, slice]:
    """``{term: slice}`` of an observation group's frame (its :class:`ObsTerm` entries in order)."""
    out, i = {}, 0
    for name, t in terms_of(section, ObsTerm).items():
        out[name] = slice(i, i + t.dim)
        i += t.dim
    return out


def obs_dim(section: Any) -> int:
    """Size of one frame of an observation group."""
    return sum(t.dim for t in terms_of(section, ObsTerm).values())
