"""Parallel building blocks of the list rebuilds: an exclusive prefix sum over blocks and a sort of
short ranges (Taichi has no CPU scan), and a running maximum many threads fold values into. Integer sums and sorted lists come out the same whichever
threads did the work, so the lists built with them, and the force sums over those lists, are the
same run to run, serial or parallel, on CPU or GPU."""

import math

import numpy as np
import taichi as ti

from tdem import fieldpool


@ti.func
def fold_max(total: ti.template(), value):
    """total[None] = max(total[None], value), read first: an atomic only when ``value`` raises it.
    Every sphere of a step folds a value into the same scalar (its overlap ratio, its displacement),
    and an atomic read-modify-write on one cache line from several threads is a contended round
    trip each time (a quarter of a two-thread step of the 10k pile); the running maximum rises a
    few times per step, so nearly every call only reads. The result is the maximum either way."""
    if value > total[None]:
        ti.atomic_max(total[None], value)


@ti.func
def sort_range(values: ti.template(), start, end):
    """Insertion sort of the i32 entries values[start:end] in increasing order (the lists sorted
    here hold a few entries, and come out nearly sorted)."""
    for a in range(start + 1, end):
        v = values[a]
        b = a
        while b > start and values[b - 1] > v:
            values[b] = values[b - 1]
            b -= 1
        values[b] = v


@ti.data_oriented
class ExclusiveScan:
    """Exclusive prefix sums of up to ``longest`` counts, in blocks of about sqrt(longest) entries
    (only the block offsets, some sqrt(n) of them, are summed by one thread). serial: every pass
    on one thread (a World whose loops run serially)."""

    def __init__(self, longest: int, serial: bool = False):
        self.block = max(64, int(math.ceil(math.sqrt(max(int(longest), 1) + 1))))
        self.offset = fieldpool.field(ti.i32, shape=(max(int(longest), 1) + 1) // self.block + 2)
        # The block length is read at run time, not compiled in: as a constant, LLVM unrolled
        # every pass's inner loop over a block (three scans in a Verlet rebuild), and the small
        # drapery's rebuild took 7 s of CPU to compile instead of 2.5 s. Loaded by the owner
        # with its other fields (layout), in the launch it makes anyway.
        self.block_length = fieldpool.field(ti.i32, shape=())
        self.one_block = max(int(longest), 1) <= self.block
        self.serial = bool(serial)

    def layout(self) -> list[tuple]:
        """(field, array) pairs the owner loads (tdem.fieldio.load_pairs): the block length."""
        return [(self.block_length, np.array(self.block, np.int32))]

    @ti.func
    def run(self, count: ti.template(), start: ti.template(), n):
        """start[k] = count[0] + ... + count[k-1] for k in [0, n] (start[n] is the total; n at most
        ``longest``), in three passes: the blocks' sums (in parallel), their offsets (one thread),
        each block's entries (in parallel). Up to one block long (``longest`` at most the block),
        the block length stays the constant it is, and LLVM folds the one block's passes small.
        serial: one pass on one thread (the blocks pay only where threads share them; the same
        integers, and a third of the code to compile at each of a rebuild's scans)."""
        if ti.static(self.serial):
            ti.loop_config(serialize=True)
            for _ in range(1):
                running = 0
                for k in range(n):
                    start[k] = running
                    running += count[k]
                start[n] = running
        else:
            self._run_in_blocks(count, start, n)

    @ti.func
    def _run_in_blocks(self, count: ti.template(), start: ti.template(), n):
        """run's three passes over blocks (threads share the first and the last)."""
        B = self.block
        if ti.static(not self.one_block):
            B = self.block_length[None]
        blocks = (n + B - 1) // B
        for b in range(blocks):
            total = 0
            for k in range(b * B, ti.min(b * B + B, n)):
                total += count[k]
            self.offset[b] = total
        ti.loop_config(serialize=True)
        for _ in range(1):
            running = 0
            for b in range(blocks):
                block_sum = self.offset[b]
                self.offset[b] = running
                running += block_sum
            start[n] = running
        for b in range(blocks):
            running = self.offset[b]
            for k in range(b * B, ti.min(b * B + B, n)):
                start[k] = running
                running += count[k]
