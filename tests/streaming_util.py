"""Shared by the streaming tests: an analysis stream fed a ground motion chunk by chunk."""

from __future__ import annotations

from typing import Any

import numpy as np


def stream_in_chunks(stream: Any, gm: Any, chunk: int) -> dict[str, np.ndarray]:
    """Advance ``stream`` (an ``AnalysisStream``) over ``gm``'s components in chunks of ``chunk``
    steps; its history columns, concatenated."""

    def part(a: Any, i: int) -> Any:
        return None if a is None else a[i:i + chunk]

    parts = [stream.advance(part(gm.ag_x, i), part(gm.ag_y, i), part(gm.ag_z, i))
             for i in range(0, gm.n, chunk)]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
