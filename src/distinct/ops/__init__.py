"""Point-cloud operators: sampling, neighbourhoods, gathering and interpolation.

One module per family, every public name importable from ``distinct.ops``:
:mod:`~distinct.ops.sampling` (farthest point sampling), :mod:`~distinct.ops.neighbours`
(k-NN and ball queries), :mod:`~distinct.ops.gather` (gathering and neighbourhood
covariances), :mod:`~distinct.ops.interpolation` (3-NN interpolation) and
:mod:`~distinct.ops.backend` (which implementation runs).

All functions are pure, batched and vectorised PyTorch (CPU or GPU), in the
spirit of PyTorch3D's ``ops``.  Conventions shared by every function:

* Point clouds are dense, batch-first tensors ``(B, N, 3)`` (channels last).
  There is no ragged batching: every cloud in a batch has ``N`` points.
* Indices are ``torch.long`` tensors of positions along the point dimension
  of the tensor they index (``0 <= idx < N``); they are never ``-1``: wherever
  a neighbourhood has fewer than the requested number of points the rule for
  *padding* is stated explicitly below, so any returned index can be used for
  gathering without a mask.
* Index-producing functions (:func:`farthest_point_sample`,
  :func:`ball_query`, :func:`knn`) run under :func:`torch.no_grad`; their
  outputs carry no autograd history.  :func:`gather_points` and
  :func:`three_nn_interpolate` are differentiable with respect to features.
* Squared Euclidean distances are computed coordinate-wise as
  ``sum_c (a_c - b_c) ** 2`` (not with the ``|a|^2 + |b|^2 - 2ab`` expansion),
  so they are exact up to one rounding per term, never negative, exactly zero
  for coincident points and independent of the order of the other points.

Two implementations of every neighbour search and of FPS, chosen by the device
of the input (``backend="auto"``, the default):

* CPU tensors use the *numpy* path: ``fpsample``'s exact FPS in Rust (QuickFPS,
  a KD-tree-bucketed FPS, where it honours the start; see
  :func:`farthest_point_sample`) and one ``scipy.spatial.cKDTree`` over the whole batch
  (clouds shifted apart so they cannot mix), queried with ``workers`` threads
  and, for ball queries, ``distance_upper_bound`` pruning.  No Python loop per
  point (FPS loops over the clouds of the batch only).
* CUDA (or any non-CPU) tensors use the *torch* path: batched, chunked
  distance blocks with ``topk``, and FPS as ``S`` vectorised iterations.

Both paths return the same indices up to the order of exactly equidistant
points (FPS: the choice among exactly tied farthest points).  Pass
``backend="torch"`` / ``"numpy"`` to force one, or change the default for a
block of code with :func:`use_backend`.  Distances returned by :func:`knn`
are always recomputed coordinate-wise from the indices (same values on both
paths).  Without ``fpsample`` installed, FPS falls back to the torch path.
"""

from distinct.ops.backend import BACKENDS, use_backend
from distinct.ops.gather import gather_points, local_covariance
from distinct.ops.interpolation import three_nn_interpolate
from distinct.ops.neighbours import (
    ball_query,
    ball_query_from_knn,
    knn,
    knn_in_radius,
    square_distance,
)
from distinct.ops.sampling import (
    FPS_STARTS,
    farthest_point_sample,
    weighted_farthest_point_sample,
)

__all__ = [
    "BACKENDS",
    "FPS_STARTS",
    "ball_query",
    "ball_query_from_knn",
    "farthest_point_sample",
    "gather_points",
    "knn",
    "knn_in_radius",
    "local_covariance",
    "square_distance",
    "three_nn_interpolate",
    "use_backend",
    "weighted_farthest_point_sample",
]
