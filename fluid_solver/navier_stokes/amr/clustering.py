"""Berger-Rigoutsos clustering of tagged cells into boxes (Berger & Rigoutsos 1991, IEEE SMC 21).

Given the tags (m, 3) of one level, returns disjoint boxes covering every tag. Recursively, for the
bounding box of the tags in a region:
  * accept it when the fraction of tagged cells (efficiency) is >= `efficiency` and it is no longer
    than `max_size` along any axis;
  * otherwise cut it, choosing in this order: a hole (a plane without tags; the one nearest the middle),
    the strongest inflection point of the signature's Laplacian (largest jump of
    d2 s between neighbouring planes where it changes sign; ties go to the middle), the middle of the
    longest axis.
Cuts never make a side shorter than `min_size` cells, so a box that cannot be cut is accepted: it is
then 'minimal' even if its efficiency is below the threshold. Signatures are bincounts of the tag
coordinates: O(m) per box, no dense array of the level.
"""
from __future__ import annotations

import numpy as np

from .boxes import volume
from .tagging import _unique_rows


def bounding_box(tags: np.ndarray) -> np.ndarray:
    return np.stack([tags.min(axis=0), tags.max(axis=0)])


def _signature(tags, box, a):
    return np.bincount(tags[:, a] - box[0, a], minlength=box[1, a] - box[0, a] + 1)


def _best_cut(tags, box, min_size):
    """(axis, k): split into planes < k and >= k (k relative to box lo), or None when no cut is allowed."""
    n = box[1] - box[0] + 1
    order = np.argsort(-n, kind="stable")             # prefer the longest axes on ties
    allowed = {a: np.arange(min_size, n[a] - min_size + 1) for a in range(3)}   # cut positions k
    sigs = {a: _signature(tags, box, a) for a in range(3)}
    # 1. holes: a zero plane; cut next to the hole nearest the middle
    best = None
    for a in order:
        ks = allowed[a]
        if ks.size == 0:
            continue
        s = sigs[a]
        zero = s == 0
        cand = ks[zero[ks - 1] | zero[np.minimum(ks, n[a] - 1)]]
        if cand.size:
            k = cand[np.argmin(np.abs(cand - n[a] / 2))]
            score = abs(k - n[a] / 2) / n[a]
            if best is None or score < best[0]:
                best = (score, a, int(k))
    if best is not None:
        return best[1], best[2]
    # 2. inflection points of the signature's Laplacian: sign change of d2 between planes k-1 and k
    best = None
    for a in order:
        ks = allowed[a]
        s = sigs[a].astype(float)
        if ks.size == 0 or s.size < 4:
            continue
        d2 = np.zeros_like(s)
        d2[1:-1] = s[2:] - 2 * s[1:-1] + s[:-2]
        ks = ks[(ks >= 2) & (ks <= n[a] - 2)]
        if ks.size == 0:
            continue
        change = d2[ks - 1] * d2[ks] < 0
        if not np.any(change):
            continue
        kk = ks[change]
        jump = np.abs(d2[kk] - d2[kk - 1])
        top = kk[jump == jump.max()]
        k = top[np.argmin(np.abs(top - n[a] / 2))]
        if best is None or jump.max() > best[0]:
            best = (jump.max(), a, int(k))
    if best is not None:
        return best[1], best[2]
    # 3. bisect the longest axis that can be cut
    for a in order:
        if allowed[a].size:
            return int(a), int(n[a] // 2)
    return None


def berger_rigoutsos(tags, efficiency: float = 0.7, min_size: int = 2, max_size: int | None = None) -> np.ndarray:
    """Disjoint boxes (n, 2, 3) covering all tags (m, 3). min_size: shortest side a cut may produce
    (cells); max_size: longest side accepted (None: unlimited)."""
    tags = np.asarray(tags, dtype=np.int64).reshape(-1, 3)
    if tags.shape[0] == 0:
        return np.zeros((0, 2, 3), dtype=np.int64)
    tags = _unique_rows(tags)
    out = []
    stack = [tags]
    while stack:                                      # loop over boxes (explicit stack, no recursion limit)
        t = stack.pop()
        box = bounding_box(t)
        n = box[1] - box[0] + 1
        eff = t.shape[0] / float(np.prod(n))
        too_long = max_size is not None and np.any(n > max_size)
        if eff >= efficiency and not too_long:
            out.append(box)
            continue
        if too_long:                                 # chop oversize boxes in the middle of the longest axis
            a = int(np.argmax(n))
            cut = (a, int(n[a] // 2))
        else:
            cut = _best_cut(t, box, min_size)
        if cut is None:
            out.append(box)
            continue
        a, k = cut
        left = t[:, a] < box[0, a] + k
        for part in (t[left], t[~left]):
            if part.shape[0]:
                stack.append(part)
    return np.array(out, dtype=np.int64).reshape(-1, 2, 3)


def efficiencies(boxes, tags) -> np.ndarray:
    """Fraction of tagged cells in each box."""
    tags = np.asarray(tags, dtype=np.int64).reshape(-1, 3)
    counts = np.array([np.all((tags >= b[0]) & (tags <= b[1]), axis=1).sum() for b in boxes])
    return counts / volume(boxes)
