"""Fixed points and local stability of a section (Poincare return) map.

``section_map(x) -> StrideResult`` is any model's ``stride``. The fixed point solves
``P(x) - x = 0`` by Newton's method with a backtracking line search; the Jacobian of ``P`` is
taken by central differences (step ``h`` per component, 1e-6 by default as in docs/conventions.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from slip_sim.models.common import StrideResult, Vector

SectionMap = Callable[[Vector], StrideResult]


class FixedPointError(RuntimeError):
    """Newton's method did not converge (the message says why)."""


@dataclass
class FixedPoint:
    """A periodic orbit and its local stability."""

    section: Vector
    residual: float
    iterations: int
    jacobian: Vector
    eigenvalues: NDArray[np.complex128]
    stride: StrideResult
    history: list[float] = field(default_factory=list)

    @property
    def max_abs_eigenvalue(self) -> float:
        return float(np.max(np.abs(self.eigenvalues)))

    @property
    def singular_values(self) -> Vector:
        return np.asarray(np.linalg.svd(self.jacobian, compute_uv=False), dtype=float)

    @property
    def contraction(self) -> float:
        """Eq 3.4 as printed: r = (sigma1^2 + sigma2^2) / 2 (2-D maps)."""
        s = self.singular_values
        return float(np.sum(s**2) / 2.0)

    @property
    def area_ratio(self) -> float:
        """sigma1 * sigma2: the ellipse-to-circle area ratio the text describes (2-D maps)."""
        return float(np.prod(self.singular_values))


def residual(section_map: SectionMap, x: Vector) -> tuple[Vector, StrideResult]:
    result = section_map(x)
    if result.fell:
        return np.full_like(x, np.nan), result
    return result.section - x, result


def jacobian(section_map: SectionMap, x: Vector, step: float | Sequence[float] = 1e-6) -> Vector:
    """Central-difference Jacobian of the section map at ``x``."""
    n = len(x)
    steps = np.broadcast_to(np.asarray(step, dtype=float), (n,))
    jac = np.empty((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = steps[j]
        plus = section_map(x + e)
        minus = section_map(x - e)
        if plus.fell or minus.fell:
            raise FixedPointError(f"the model falls within {steps[j]:g} of the orbit in component {j}")
        jac[:, j] = (plus.section - minus.section) / (2.0 * steps[j])
    return jac


def find_fixed_point(
    section_map: SectionMap,
    guess: Vector,
    *,
    tolerance: float = 1e-10,
    max_iterations: int = 30,
    step: float | Sequence[float] = 1e-6,
    progress: Callable[[int, float], None] | None = None,
) -> FixedPoint:
    """Newton with backtracking line search on ``P(x) - x``; then the Jacobian at the solution."""
    x = np.array(guess, dtype=float)
    f, stride = residual(section_map, x)
    if not np.all(np.isfinite(f)):
        raise FixedPointError(f"the model falls in the first stride from the guess ({stride.fall_reason})")
    norm = float(np.linalg.norm(f))
    history = [norm]
    iterations = 0
    while norm > tolerance and iterations < max_iterations:
        iterations += 1
        jac = jacobian(section_map, x, step)
        try:
            dx = np.linalg.solve(jac - np.eye(len(x)), -f)
        except np.linalg.LinAlgError as exc:
            raise FixedPointError("singular Newton matrix (the orbit is degenerate)") from exc
        lam = 1.0
        while True:
            x_try = x + lam * dx
            f_try, stride_try = residual(section_map, x_try)
            norm_try = float(np.linalg.norm(f_try)) if np.all(np.isfinite(f_try)) else math.inf
            if norm_try < (1.0 - 1e-4 * lam) * norm or (norm_try < norm and lam < 1e-3):
                break
            lam *= 0.5
            if lam < 1e-6:
                raise FixedPointError(
                    f"line search failed after {iterations} Newton steps (residual {norm:.3e})"
                )
        x, f, norm, stride = x_try, f_try, norm_try, stride_try
        history.append(norm)
        if progress is not None:
            progress(iterations, norm)
    if norm > tolerance:
        raise FixedPointError(f"no convergence in {max_iterations} Newton steps (residual {norm:.3e})")
    jac = jacobian(section_map, x, step)
    eig = np.asarray(np.linalg.eigvals(jac), dtype=complex)
    return FixedPoint(x, norm, iterations, jac, eig, stride, history)
