"""Stride engines for the studies: the models' own stride maps, or the numba fast engine when it exists.

An engine offers ``stride(section) -> StrideResult`` (plugs into :func:`find_fixed_point`) and
``iterate(sections, max_strides, center=None, radius=None) -> IterateResult`` (many initial conditions,
many strides; the basin's work):

- ``returned_at[i]``: the first stride k >= 1 after which the section is inside the neighbourhood
  ``|x - center| < radius`` (component-wise), -1 if it fell first, 0 if neither within ``max_strides``
  (with no ``center`` every run goes the full ``max_strides`` unless it falls);
- ``fell_at[i]``: the stride in which it fell (1-based), -1 if it did not;
- ``final[i]``: the last section reached (the one inside the neighbourhood for a return), a NaN row if
  it fell (as ``slip_sim.fast``).

``accurate`` is the models' own ``sim.stride`` in a Python loop. ``fast`` is
``slip_sim.fast.fast_engine_for(sim)`` (a separate package; its import is guarded; the RK8 scheme for
the one-leg models, the replica for the biped), called through :class:`FastAdapter`, which checks the
shapes it returns. ``auto`` is fast when ``slip_sim.fast`` imports and supports the model, else accurate. ``rk8`` is the
fast engine on its RK8 scheme for every model (``fast`` for actuated-SLIP and Trunk-SLIP; for the biped
its opt-in RK8, ~3x the replica's speed, whose basin verdicts agree with the replica's on >= 99.5 % of
the sampled states, :mod:`slip_sim.analysis.basin_volume`).
:func:`exact_engine` is the fast replica for every model that has one, else accurate: for results that
must be the accurate engine's to the last digit (the bag analysis's comparison with the model).

Every engine has a ``label`` naming what produced its strides ("accurate", "fast (rk8)", "fast
(replica)"); the studies write it into their rows and summaries.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from slip_sim.models.common import StrideResult, Vector

ENGINES = ("accurate", "fast", "auto", "rk8")


class EngineError(RuntimeError):
    """The requested engine cannot run this model (one line)."""


@dataclass
class IterateResult:
    returned_at: NDArray[np.int64]
    fell_at: NDArray[np.int64]
    final: NDArray[np.float64]


class Engine(Protocol):
    name: str
    label: str

    @property
    def compiles_first_stride(self) -> bool:
        """Whether the first stride compiles machine code first (the fast engine, not cached yet)."""
        ...

    def stride(self, section: Vector, terrain: Vector | None = None) -> StrideResult: ...

    def iterate(
        self, sections: NDArray[np.float64], max_strides: int, center: Vector | None = None,
        radius: Vector | None = None,
    ) -> IterateResult: ...


def inside(section: Vector, center: Vector, radius: Vector) -> bool:
    return bool(np.all(np.abs(section - center) < radius))


# AccurateEngine and FastAdapter implement the Engine protocol above: their signatures and the
# first lines of iterate (the batch's shape) are the protocol's, the work differs.
class AccurateEngine:
    """The model's own stride map (``sim.stride``), one initial condition at a time."""

    name = "accurate"
    label = "accurate"
    compiles_first_stride = False

    def __init__(self, sim: Any) -> None:
        self.sim = sim

    def stride(self, section: Vector, terrain: Vector | None = None) -> StrideResult:
        """One stride, on ``terrain`` (packed, in the stride's frame; default the model's ground)."""
        x = np.asarray(section, dtype=float)
        result: StrideResult = self.sim.stride(x) if terrain is None else self.sim.stride(x, terrain=terrain)
        return result

    def iterate(
        self, sections: NDArray[np.float64], max_strides: int, center: Vector | None = None,
        radius: Vector | None = None,
    ) -> IterateResult:
        sections = np.atleast_2d(np.asarray(sections, dtype=float))
        count = sections.shape[0]
        returned = np.zeros(count, dtype=np.int64)
        fell = np.full(count, -1, dtype=np.int64)
        final = sections.copy()
        check = center is not None and radius is not None
        for i in range(count):
            x = sections[i].copy()
            for k in range(1, max_strides + 1):
                result = self.stride(x)
                if result.fell or not np.all(np.isfinite(result.section)):
                    returned[i], fell[i] = -1, k
                    x = np.full_like(x, math.nan)
                    break
                x = result.section
                if check and inside(x, center, radius):  # type: ignore[arg-type]
                    returned[i] = k
                    break
            final[i] = x
        return IterateResult(returned, fell, final)


class FastAdapter:
    """``slip_sim.fast``'s engine behind the :class:`Engine` interface, with its outputs checked."""

    name = "fast"

    def __init__(self, fast: Any) -> None:
        self.fast = fast
        self.label = f"fast ({fast.scheme})" if getattr(fast, "scheme", "") else "fast"

    @property
    def compiles_first_stride(self) -> bool:
        return bool(getattr(self.fast, "stride_compiles", False))

    def stride(self, section: Vector, terrain: Vector | None = None) -> StrideResult:
        """One stride, on ``terrain`` (packed, in the stride's frame; default the model's ground)."""
        x = np.asarray(section, dtype=float)
        result = self.fast.stride(x) if terrain is None else self.fast.stride(x, terrain=terrain)
        section_out = np.asarray(result.section, dtype=float)
        if section_out.shape != np.shape(section):
            raise EngineError(f"the fast engine returned a section of shape {section_out.shape}")
        return StrideResult(
            section_out, bool(result.fell), str(result.fall_reason), float(result.stride_time),
            float(result.stride_length), float(result.hip_work), list(getattr(result, "events", [])),
        )

    def iterate(
        self, sections: NDArray[np.float64], max_strides: int, center: Vector | None = None,
        radius: Vector | None = None,
    ) -> IterateResult:
        sections = np.atleast_2d(np.asarray(sections, dtype=float))
        count = sections.shape[0]
        c = None if center is None else np.asarray(center, dtype=float)
        r = None if radius is None else np.asarray(radius, dtype=float)
        out = self.fast.iterate(sections, int(max_strides), center=c, radius=r)
        returned = np.asarray(out.returned_at, dtype=np.int64).reshape(-1)
        fell = np.asarray(out.fell_at, dtype=np.int64).reshape(-1)
        final = np.asarray(out.final, dtype=float)
        if returned.shape != (count,) or fell.shape != (count,) or final.shape != sections.shape:
            raise EngineError(
                f"the fast engine's iterate returned shapes {returned.shape}, {fell.shape}, {final.shape} "
                f"for {sections.shape} initial conditions"
            )
        return IterateResult(returned, fell, final)


def _fast_engine(sim: Any, exact: bool = False, scheme: str | None = None) -> tuple[Any, str]:
    """(``slip_sim.fast``'s engine for ``sim`` or None, why not); ``exact``: its replica scheme;
    ``scheme``: that scheme for every model ("rk8")."""
    try:
        from slip_sim.fast import fast_engine_for  # type: ignore[import-not-found, unused-ignore]
    except ImportError as exc:
        return None, f"slip_sim.fast is not importable ({exc})"
    except Exception as exc:  # a broken fast package must not take the accurate path down with it
        return None, f"slip_sim.fast failed to import ({type(exc).__name__}: {exc})"
    try:
        fast = fast_engine_for(sim, exact=exact, scheme=scheme)
    except Exception as exc:
        return None, f"slip_sim.fast failed for this model ({type(exc).__name__}: {exc})"
    if fast is None:
        return None, "slip_sim.fast does not support this model or configuration"
    return fast, ""


def resolve_engine(sim: Any, choice: str) -> str:
    """The engine ``choice`` resolves to for this model: 'accurate', 'fast' or 'rk8' (EngineError if
    impossible)."""
    if choice not in ENGINES:
        raise EngineError(f"unknown engine {choice!r}; choose one of: {', '.join(ENGINES)}")
    if choice == "accurate":
        return "accurate"
    if choice == "rk8":
        rk8, why = _fast_engine(sim, scheme="rk8")
        if rk8 is None:
            raise EngineError(f"--engine rk8: {why}")
        return "rk8"
    fast, why = _fast_engine(sim)
    if fast is not None:
        return "fast"
    if choice == "fast":
        raise EngineError(f"--engine fast: {why}")
    return "accurate"


def exact_engine(sim: Any) -> Engine:
    """The fastest engine whose strides are the accurate engine's to the last bit: the model's fast
    replica (``fast_engine_for(sim, exact=True)``: a biped stride ~0.25 ms instead of ~30 ms; numba
    compiles it on first use) where it has one, else the model's own stride map."""
    fast, _ = _fast_engine(sim, exact=True)
    return FastAdapter(fast) if fast is not None else AccurateEngine(sim)


def make_engine(sim: Any, name: str) -> Engine:
    """The engine ``name`` ('accurate', 'fast' or 'rk8', as resolved) for ``sim``."""
    if name == "accurate":
        return AccurateEngine(sim)
    fast, why = _fast_engine(sim, scheme="rk8" if name == "rk8" else None)
    if fast is None:
        raise EngineError(f"fast engine: {why}")
    return FastAdapter(fast)

