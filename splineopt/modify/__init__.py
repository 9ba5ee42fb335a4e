"""Local modification as kernels: every correction (B-spline fixed and optimal, quintic and trigonometric
patches, the global recompute) takes arrays or :class:`~splineopt.splines.lineage.Pieces` and returns new
ones, never a trajectory.  Imports :mod:`splineopt.splines` only (and errors / validation).

* :mod:`.bspline_weights` — the control-row weights of one knot (:func:`correction_weights`), built from
  :mod:`.bspline_fixed` (eq. 11, eq. 16, Theorem 1) and :mod:`.bspline_optimal` (math.md §4);
* :mod:`.bspline_batch` — the same weights for every knot at once (vectorised; the S / minmax LPs by
  certified vertex enumeration), behind :meth:`splineopt.Trajectory.prepare_modifications`;
* :mod:`.bspline` — applying them to the pieces, several knots at once;
* :mod:`.patches` — quintic (:mod:`.quintic`) and trigonometric patches; :mod:`.patch_batch` — their maps for
  every knot at once;
* :mod:`.recompute` — the global baseline.
"""

from .bspline_common import CRITERIA, Correction

__all__ = ["CRITERIA", "Correction"]
