"""Fast stride engine: numba-compiled stride maps of the three models (no ROS).

    engine = fast_engine_for(registry.build(config))     # None when the simulator has no fast form
    result = engine.stride(section)                      # a StrideResult, like sim.stride(section)
    basin = engine.iterate(grid, 300, center=p_star, radius=neighbourhood)

The same models as the accurate engine (``sim.stride``), which stays the reference: the kernels
compile the models' and laws' own scalar functions (right-hand sides, laws, events, impact, sections),
with the same phases and section definitions. Two schemes (``slip_sim.fast.kernels``):

* replica (``fast_engine_for(sim, exact=True)``; the biped's default; its RK8 scheme is opt-in,
  ``fast_engine_for(sim, scheme="rk8")``, ``--engine rk8`` in the studies): the accurate engine's own
  RK4 + Brent, compiled: the same numbers to the last bit, fixed points and eigenvalues included.
* RK8 (actuated-SLIP and Trunk-SLIP default): stance on a fixed-step 8th-order scheme, exact
  ballistic flight with the accurate engine's event grid; ~10-20x faster than the replica. Fixed
  points within ~1e-11 of the accurate engine's (2e-9 for the unstable case a). Eigenvalues: the
  accurate engine's, from Jacobians with the project's step 1e-6, carry up to ~2e-6 of noise from its
  1e-12 event-time tolerance; RK8's (events to 1e-15) do not, so the two differ by up to ~2e-6 at
  step 1e-6 and by < 5e-7 at step 1e-5 (tested). Use the replica where the accurate engine's exact
  digits matter.

Supported: actuated-SLIP with a constant stance torque, Trunk-SLIP with every chapter-4 stance law
and leg reset (cases a-d, combined), the biped with the layered controller (real-time law, optional
transition and speed regulators, their memory in the section as ``Biped.section_names``); continuous
control mode only (sampled: None). ``engine.params`` is the model's float64 parameter array: one
compilation serves every value.

``iterate`` runs the stride loop inside numba, the initial sections spread over one thread per core
(the kernels release the GIL). Compilation is cached on disk (numba ``cache=True``, in
``slip_sim/fast/__pycache__`` unless ``NUMBA_CACHE_DIR`` is set), stamped with a hash of every source
file the kernels compile (``slip_sim.fast.cache``), so an edit to a model or law recompiles: the first
use in a fresh checkout, or after such an edit, compiles every kernel it touches (~1 min for all of
them on this machine), later processes load the cache in ~1 s.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from slip_sim.fast.jit_engines import IterateResult, make_engine
from slip_sim.models.common import StrideResult

__all__ = ["FastEngine", "IterateResult", "fast_engine_for"]


class FastEngine(Protocol):
    """What :func:`fast_engine_for` returns."""

    section_names: tuple[str, ...]

    @property
    def kernel_name(self) -> str:
        """Its stride kernel's name (one per model and scheme)."""
        ...

    @property
    def stride_compiles(self) -> bool:
        """Whether its first stride compiles the kernel (neither in this process nor in the cache)."""
        ...

    def stride(self, section: np.ndarray, terrain: np.ndarray | None = None) -> StrideResult:
        """One stride (fields as the accurate engine fills them; ``events`` empty), on ``terrain``
        (packed, in the stride's frame; default the simulator's ground)."""
        ...

    def iterate(
        self,
        sections: np.ndarray,
        max_strides: int,
        center: np.ndarray | None = None,
        radius: np.ndarray | None = None,
    ) -> IterateResult:
        """Many strides from each row of ``sections`` (N, n), the loop inside numba, parallel over rows."""
        ...


def fast_engine_for(sim: object, *, exact: bool = False, scheme: str | None = None) -> FastEngine | None:
    """The fast engine of ``sim = registry.build(config)``; None if unsupported (sampled control mode,
    a law the kernels do not implement, an unknown simulator).

    ``exact=False`` (default): actuated-SLIP and Trunk-SLIP on the RK8 scheme, the biped on the
    replica. ``exact=True``: the replica for every model (the accurate engine's numbers to the last bit,
    ~10x slower than RK8). ``scheme="rk8"``: RK8 for every model, the biped's opt-in one included."""
    engine: FastEngine | None = make_engine(sim, exact, scheme)
    return engine
