"""The (min,+) product that carries the COE update in distance form.

With ``V = γ^D`` (D the number of steps, ``D = ∞`` for ``V = 0``), the COE-VI sweep of paper §4.2,
``V₂(s, g) = max_m V(s, m)·V(m, g)``, is exactly ``D₂(s, g) = min_m D(s, m) + D(m, g)``: γ^x is
strictly decreasing, so the max of a product is the min of a sum. Integers stay exact at any distance,
where ``γ^d`` itself underflows (float32 at γ = 0.9 past d ≈ 990), and int16 moves a quarter of the
bytes a float64 product moves. The product is blocked over rows and subgoals so the broadcast
temporary stays in cache, skips blocks that cannot win, and runs on a GPU tensor unchanged.
"""

from __future__ import annotations

import torch


def distance_dtype(n_states: int) -> tuple[torch.dtype, int]:
    """The integer dtype for distances on ``n_states`` states and its "unreachable" value ``INF``.

    ``INF + INF`` must not overflow and every finite distance (at most ``n_states - 1``) must be below
    ``INF``: int16 with ``INF = 16383`` up to 16,383 states, int32 with ``INF = 2^30 - 1`` beyond.
    """
    if n_states < 16383:
        return torch.int16, 16383
    return torch.int32, (1 << 30) - 1


def default_blocks(device: torch.device) -> tuple[int, int]:
    """(row block, subgoal block): tuned on a 2-core CPU (a dense N = 1,747 sweep in about 0.6 s);
    larger on a GPU, where the temporary can be bigger."""
    return (256, 64) if device.type == "cuda" else (32, 32)


def minplus(a: torch.Tensor, b: torch.Tensor, inf: int, block_rows: int | None = None,
            block_mid: int | None = None) -> torch.Tensor:
    """``out[s, g] = min(min_m a[s, m] + b[m, g], inf)`` for integer (N, M) and (M, K) tensors.

    A block of subgoals ``m`` is skipped for a block of rows when every ``a[s, m]`` there is ``inf``
    (``V(s, m) = 0``: those products are 0 and cannot win). The result is the same; early COE sweeps,
    where few pairs are known yet, and boards with unconnected parts get cheaper.
    """
    if a.shape[1] != b.shape[0]:
        raise ValueError(f"inner sizes differ: {tuple(a.shape)} and {tuple(b.shape)}")
    br, bm = default_blocks(a.device)
    br, bm = block_rows or br, block_mid or bm
    n, m = a.shape
    n_mid = -(-m // bm)
    known = torch.nn.functional.pad(a < inf, (0, n_mid * bm - m))
    out = torch.full((n, b.shape[1]), inf, dtype=a.dtype, device=a.device)
    for r0 in range(0, n, br):
        tile = out[r0:r0 + br]
        rows = a[r0:r0 + br]
        live = known[r0:r0 + br].view(-1, n_mid, bm).any(dim=2).any(dim=0).tolist()
        for j in (j for j, ok in enumerate(live) if ok):
            m0 = j * bm
            part = (rows[:, m0:m0 + bm, None] + b[None, m0:m0 + bm, :]).amin(dim=1)
            torch.minimum(tile, part, out=tile)
    return out.clamp_(max=inf)


def minplus_argmin(a: torch.Tensor, b: torch.Tensor, inf: int, block_rows: int = 32) -> torch.Tensor:
    """The ``m`` that attains ``min_m a[s, m] + b[m, g]`` (lowest index on ties), as int64 (N, K).
    Slower than :func:`minplus`; used where the subgoal itself is wanted."""
    n = a.shape[0]
    out = torch.empty((n, b.shape[1]), dtype=torch.int64, device=a.device)
    for r0 in range(0, n, block_rows):
        total = a[r0:r0 + block_rows, :, None].to(torch.int32) + b[None].to(torch.int32)
        out[r0:r0 + block_rows] = total.argmin(dim=1)
    return out
