"""Cutting a campaign into chunks, each with its own reproducible random stream.

A chunk's stream is ``SeedSequence(seed, spawn_key=(index,))``, which is exactly the ``index``-th child of
``SeedSequence(seed).spawn(n_chunks)``. It depends only on the campaign seed and the chunk index, so the
numbers a chunk draws never depend on which executor ran it, on how many workers there were, or on the
order in which chunks finished.
"""

from __future__ import annotations

import operator
from dataclasses import dataclass

import numpy as np

__all__ = ["Chunk", "plan_chunks", "resolve_seed"]


@dataclass(frozen=True)
class Chunk:
    """One unit of work: items ``start .. start + size - 1`` of a campaign.

    Parameters
    ----------
    index : int
        Position of the chunk in the campaign (0-based); results are combined in this order.
    start : int
        Index of the chunk's first item in the whole campaign.
    size : int
        Number of items in the chunk (the last chunk may be smaller than the others).
    seed_entropy : int
        The campaign seed (entropy of the root ``SeedSequence``).
    spawn_key : tuple of int
        Spawn key of the chunk's ``SeedSequence``: ``spawn_prefix + (index,)`` for chunks made by
        :func:`plan_chunks` (``(index,)`` by default).
    """

    index: int
    start: int
    size: int
    seed_entropy: int
    spawn_key: tuple[int, ...]

    @property
    def stop(self) -> int:
        """One past the index of the chunk's last item."""
        return self.start + self.size

    @property
    def items(self) -> range:
        """Campaign-wide indices of the chunk's items (e.g. to pick sweep points)."""
        return range(self.start, self.stop)

    def seed_sequence(self) -> np.random.SeedSequence:
        """The chunk's ``SeedSequence``; with no spawn prefix, ``SeedSequence(seed).spawn(n_chunks)[index]``."""
        return np.random.SeedSequence(self.seed_entropy, spawn_key=self.spawn_key)

    def rng(self) -> np.random.Generator:
        """A fresh generator on the chunk's stream (same numbers on every call and on every executor)."""
        return np.random.Generator(np.random.PCG64(self.seed_sequence()))


def resolve_seed(seed: int | None) -> int:
    """Return the campaign seed as a non-negative int, drawing fresh OS entropy when ``seed`` is None.

    The drawn value is recorded in the campaign result, so even an unseeded campaign can be reproduced.

    Raises
    ------
    ValueError
        If ``seed`` is negative or not an integer.
    """
    if seed is None:
        return int(np.random.SeedSequence().entropy)
    try:
        value = operator.index(seed)  # accepts numpy integers, refuses floats and strings
    except TypeError:
        raise ValueError(f"seed must be a non-negative integer or None, got {seed!r}") from None
    if value < 0:
        raise ValueError(f"seed must be a non-negative integer or None, got {seed!r}")
    return value


def plan_chunks(n_items: int, chunk_size: int, seed: int, spawn_prefix: tuple[int, ...] = ()) -> tuple[Chunk, ...]:
    """Cut ``n_items`` items into consecutive chunks of ``chunk_size`` items (the last one may be short).

    Parameters
    ----------
    n_items : int
        Total number of items (Monte Carlo samples, sweep points, ...); 0 gives no chunks.
    chunk_size : int
        Items per chunk, at least 1.
    seed : int
        Non-negative campaign seed (see :func:`resolve_seed`).
    spawn_prefix : tuple of int
        Prepended to every chunk's spawn key, so several campaigns under one seed (one per controller,
        per sweep branch, ...) get independent streams: chunk ``i`` draws from
        ``SeedSequence(seed, spawn_key=spawn_prefix + (i,))``, which is
        ``SeedSequence(seed, spawn_key=spawn_prefix).spawn(n_chunks)[i]``.

    Returns
    -------
    tuple of Chunk
        Chunks in index order; chunk ``i`` carries spawn key ``spawn_prefix + (i,)``.

    Raises
    ------
    ValueError
        If ``n_items`` is negative, ``chunk_size`` is smaller than 1, or ``seed`` or ``spawn_prefix`` is
        invalid.
    """
    n_items = _non_negative_int("n_items", n_items)
    chunk_size = _non_negative_int("chunk_size", chunk_size)
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be at least 1, got {chunk_size}")
    seed = resolve_seed(seed)
    prefix = tuple(_non_negative_int("spawn_prefix entry", k) for k in spawn_prefix)
    n_chunks = -(-n_items // chunk_size)
    return tuple(
        Chunk(
            index=i,
            start=i * chunk_size,
            size=min(chunk_size, n_items - i * chunk_size),
            seed_entropy=seed,
            spawn_key=(*prefix, i),
        )
        for i in range(n_chunks)
    )


def _non_negative_int(name: str, value: object) -> int:
    try:
        number = operator.index(value)
    except TypeError:
        raise ValueError(f"{name} must be a non-negative integer, got {value!r}") from None
    if number < 0:
        raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
    return number
