"""Per-link clearance bounds from earlier samples: each moving link's clearance is Lipschitz in α.

Every point of the upper arm and of the forearm moves at most R (the circle's radius) per
radian of α, so each link's own clearance to an obstacle changes at most R·|Δα| between two
angles. A lower bound v of it at a sampled α₀ therefore bounds it at any α by v − R·|α − α₀|.
:class:`LinkHistory` keeps the per-link values of every sample of expensive functions (meshes)
and answers those bounds for new angles from their nearest sampled neighbours, so that a link
whose bound already exceeds the other link's exact value needs no distance query.
"""

from __future__ import annotations

import math

import numpy as np

_SPAN = 8.0  # key = function · _SPAN + α + π: one sorted array for every function's samples


class LinkHistory:
    """Sampled per-link clearance lower bounds (m) of functions, sorted by (function, α).

    Args:
        lipschitz: (F,) per function, the rate (m/rad) at which each link's clearance can
            change with α.
        links: how many moving links a sample holds values for.
    """

    def __init__(self, lipschitz: np.ndarray, links: int = 2) -> None:
        self.lipschitz = lipschitz
        self.key = np.empty(0)
        self.fid = np.empty(0, dtype=np.int64)
        self.alpha = np.empty(0)
        self.value = np.empty((0, links))

    def bounds(self, fid: np.ndarray, alphas: np.ndarray) -> np.ndarray:
        """Lower bounds (K, links) in m of each link's clearance at rows (function, α in rad)
        from the nearest earlier sample on either side (−inf where there is none)."""
        out = np.full((fid.size, self.value.shape[1]), -np.inf)
        if not self.key.size:
            return out
        j = np.searchsorted(self.key, _keys(fid, alphas))
        rate = self.lipschitz[fid][:, None]
        for side in (j - 1, j):
            ok = (side >= 0) & (side < self.key.size)
            at = np.where(ok, side, 0)
            ok &= self.fid[at] == fid
            # The real angle gap, not the key's: rounding in the key only picks the neighbour.
            gap = np.abs(alphas - self.alpha[at])[:, None]
            out = np.where(ok[:, None], np.maximum(out, self.value[at] - rate * gap), out)
        return out

    def add(self, fid: np.ndarray, alphas: np.ndarray, values: np.ndarray) -> None:
        """Remember the per-link lower bounds ``values`` (K, links), m, of rows (fid, α)."""
        keys = _keys(fid, alphas)
        order = np.argsort(keys, kind="stable")
        keys, fid, alphas, values = keys[order], fid[order], alphas[order], values[order]
        at = np.searchsorted(self.key, keys)
        self.key = np.insert(self.key, at, keys)
        self.fid = np.insert(self.fid, at, fid)
        self.alpha = np.insert(self.alpha, at, alphas)
        self.value = np.insert(self.value, at, values, axis=0)


def _keys(fid: np.ndarray, alphas: np.ndarray) -> np.ndarray:
    return fid * _SPAN + (alphas + math.pi)
