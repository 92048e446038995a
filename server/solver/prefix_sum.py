"""Exclusive prefix sum of int32 counts that allocates nothing when it runs.

Warp's `wp.utils.array_scan` asks CUB for scratch memory on every call; inside a CUDA
graph that is a memory-allocation node, which a conditional graph node's body may not hold
(CUDA refuses the capture). The grid sort's scan runs in such a body (it is skipped on
the substeps where no scene rebuilds), so it uses this one: its scratch (the per-tile sums
of each level) is allocated once, when the scan is made for a length.

Scan of n values: each tile of TILE values is scanned in its own block and its total kept;
the totals are scanned the same way (one level up, recursively, until one tile holds them
all); then each tile adds the scanned total of the tiles before it. Integer sums: the
result is exact and the same on every run.
"""

from __future__ import annotations

import warp as wp

TILE = 1024  # values a block scans
BLOCK_THREADS = 256  # threads of a scanning block (each holds TILE / BLOCK_THREADS values)


@wp.kernel
def scan_tiles(values: wp.array(dtype=wp.int32), scanned: wp.array(dtype=wp.int32),
               tile_totals: wp.array(dtype=wp.int32)):
    b = wp.tid()
    tile = wp.tile_load(values, shape=TILE, offset=b * TILE)  # past the end: zeros
    wp.tile_store(scanned, wp.tile_scan_exclusive(tile), offset=b * TILE)
    wp.tile_store(tile_totals, wp.tile_sum(tile), offset=b)


@wp.kernel
def add_tile_offsets(scanned: wp.array(dtype=wp.int32),
                     tile_offsets: wp.array(dtype=wp.int32), n: int):
    i = wp.tid()
    if i < n:
        scanned[i] = scanned[i] + tile_offsets[i // TILE]


class ExclusiveScan:
    """out[i] = sum of values[:i] for int32 arrays of length n, on one device."""

    def __init__(self, n: int, device) -> None:
        if n < 0:
            raise ValueError(f"scan length must be >= 0, not {n}")
        self.n = int(n)
        self.device = wp.get_device(device)
        # one (totals, scanned totals) pair per level above the values
        self._levels: list[tuple[wp.array, wp.array]] = []
        length = self.n
        while length > TILE:
            tiles = _tiles(length)
            self._levels.append((wp.zeros(tiles, dtype=wp.int32, device=self.device),
                                 wp.zeros(tiles, dtype=wp.int32, device=self.device)))
            length = tiles
        self._top_total = wp.zeros(1, dtype=wp.int32, device=self.device)

    def __call__(self, values: wp.array, out: wp.array) -> None:
        for name, arr in (("values", values), ("out", out)):
            if arr.shape != (self.n,) or arr.dtype != wp.int32:
                raise ValueError(f"{name} must be int32 of length {self.n}, "
                                 f"not {arr.dtype.__name__} of {arr.shape[0]}")
        if self.n > 0:
            self._scan(values, out, self.n, 0)

    def _scan(self, values: wp.array, out: wp.array, n: int, level: int) -> None:
        if n <= TILE:  # one tile: its own scan, no offsets
            self._launch_tiles(values, out, self._top_total, 1)
            return
        totals, scanned_totals = self._levels[level]
        tiles = _tiles(n)
        self._launch_tiles(values, out, totals, tiles)
        self._scan(totals, scanned_totals, tiles, level + 1)
        wp.launch(add_tile_offsets, dim=n, inputs=[out, scanned_totals, n],
                  device=self.device)

    def _launch_tiles(self, values, out, totals, tiles: int) -> None:
        wp.launch_tiled(scan_tiles, dim=tiles, inputs=[values, out, totals],
                        block_dim=BLOCK_THREADS, device=self.device)


def _tiles(n: int) -> int:
    return (n + TILE - 1) // TILE
