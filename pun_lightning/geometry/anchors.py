"""HEALPix anchor viewpoints: the sphere sampling on which every uncertainty map (UMap) lives.

PROTOCOL §1: the HEALPix directions of ``nside`` (RING order, healpy's default) rotated minimally
so that pixel 0 lands on +Z form the *canonical* anchor set; the anchor set of a view direction ``v``
is the canonical set rotated minimally from +Z to ``v``. Anchor ``k`` of a view is entry ``k`` of its
UMap, and anchor 0 is the view itself.

All directions here are unit vectors in the world frame (Z up); multiply by the camera radius for
camera positions.
"""

from __future__ import annotations

import functools
import numbers

import numpy as np

from pun_lightning.geometry.sphere import minimal_rotation, normalize

#: The anchor count of the paper (nside 2).
DEFAULT_NSIDE = 2
_PLUS_Z = np.array([0.0, 0.0, 1.0])


def check_nside(nside: object) -> int:
    """``nside`` as an int, or a ValueError saying what is accepted."""
    if isinstance(nside, bool) or not isinstance(nside, numbers.Integral) or int(nside) < 1:
        raise ValueError(f"nside must be a positive integer (1 → 12 anchors, 2 → 48, 3 → 108), got {nside!r}")
    return int(nside)


def num_anchors(nside: int) -> int:
    """Number of anchors (HEALPix pixels) for ``nside``: ``12 · nside²``."""
    return 12 * check_nside(nside) ** 2


def nside_for_num_anchors(count: int) -> int:
    """The ``nside`` whose anchor set has ``count`` anchors; ValueError when none has."""
    nside = round(np.sqrt(count / 12.0)) if count > 0 else 0
    if nside < 1 or 12 * nside * nside != count:
        raise ValueError(f"{count} is not a HEALPix anchor count; valid counts are 12·nside², e.g. 12, 48, 108")
    return nside


def healpix_directions(nside: int) -> np.ndarray:
    """(K, 3) unit vectors of the HEALPix pixel centres, RING order, unrotated."""
    nside = check_nside(nside)
    import healpy  # deferred: 1.9 s to import, and only this function needs it

    x, y, z = healpy.pix2vec(nside, np.arange(12 * nside * nside), nest=False)
    return np.stack([x, y, z], axis=-1).astype(np.float64)


@functools.lru_cache(maxsize=8)
def _canonical_anchors_cached(nside: int) -> np.ndarray:
    directions = healpix_directions(nside)
    rotation = minimal_rotation(directions[0], _PLUS_Z)
    anchors = directions @ rotation.T
    anchors[0] = _PLUS_Z  # exact, rather than within rounding
    anchors.setflags(write=False)
    return anchors


def canonical_anchors(nside: int = DEFAULT_NSIDE) -> np.ndarray:
    """(K, 3) canonical anchor directions: HEALPix rotated so that pixel 0 is +Z. Read-only."""
    return _canonical_anchors_cached(check_nside(nside))


def view_rotations(view_directions: np.ndarray) -> np.ndarray:
    """(..., 3) view directions → (..., 3, 3) minimal rotations taking +Z to each view.

    A view at exactly −Z gets the half-turn about +Y (see ``minimal_rotation``).
    """
    return minimal_rotation(_PLUS_Z, normalize(view_directions, name="view_directions"))


def view_anchors(view_directions: np.ndarray, nside: int = DEFAULT_NSIDE) -> np.ndarray:
    """Anchor sets of many views at once.

    Args:
        view_directions: (..., 3) directions from the object centre to each camera (any length).
        nside: HEALPix resolution of the anchor set.

    Returns:
        (..., K, 3) unit anchor directions; ``[..., 0, :]`` equals the normalised view direction.
    """
    canonical = canonical_anchors(nside)
    rotations = view_rotations(view_directions)
    return np.einsum("...ij,kj->...ki", rotations, canonical)
