"""Finite differences of the layout energy along a node's move, shared by the gradient tests."""

from collections.abc import Callable

import numpy as np


def central_difference(
    obj, emb, i: int, direction: np.ndarray, h: float, accept: Callable | None = None
) -> float | None:
    """Central difference of ``obj``'s energy when node ``i`` of ``emb`` moves by ``+-h``
    times ``direction`` ((2,), in its tangent plane; a constraint tangent for boundary and crease
    nodes).

    ``accept(plus, minus)`` may refuse the two moved embeddings (e.g. when the move changes the
    overlay's combinatorics, so the energy is another smooth function): then ``None``.
    """
    D = np.zeros((emb.layout.num_nodes, 2))
    D[i] = h * np.asarray(direction, float)
    plus, minus = emb.moved(D), emb.moved(-D)
    if accept is not None and not accept(plus, minus):
        return None
    energy = [obj.evaluate(e, grad=False).energy for e in (plus, minus)]
    return (energy[0] - energy[1]) / (2 * h)


def richardson(difference: Callable[[float], float], h: float) -> float:
    """Richardson extrapolation of a central difference from steps ``h`` and ``h / 2``: near
    slivers the energy is strongly curved and the O(h^2) term of one difference would dominate."""
    return (4 * difference(h / 2) - difference(h)) / 3
