"""The greedy loop of the automatic layout's simplification (:mod:`~layoutopt.layout.init.auto`).

:class:`Simplifier` collapses the cheapest candidates first
(:mod:`~layoutopt.layout.init.auto_costs`) in rounds, each keeping :data:`ROUND_KEEP` of the quads, with the local operations of
:mod:`~layoutopt.layout.init.quadops`; an operation stands only if the quads it changes pass the
shape tests (:mod:`~layoutopt.layout.init.auto_shape`) and the surface stays within the deviation
bound (:mod:`~layoutopt.layout.init.auto_deviation`). Edge rotations and tangential smoothing
follow each round; a snapshot before each round lets a repair rerun from where its edge-length
caps first apply. With feature curves (:class:`~layoutopt.layout.init.auto_creases.CreaseRules`)
merges keep to the curves, curve vertices go in pairs along them, crease edges are not rotated
and curve vertices not smoothed; without them nothing here changes.
"""

from __future__ import annotations

import heapq

import numpy as np

from layoutopt.errors import LayoutError
from layoutopt.layout.init.auto_costs import CostWeights, chord_cost, diagonal_costs
from layoutopt.layout.init.auto_creases import CreaseRules
from layoutopt.layout.init.auto_deviation import DeviationBounds
from layoutopt.layout.init.auto_shape import ShapeTests, over_caps
from layoutopt.layout.init.quadops import EditableQuadMesh
from layoutopt.surface.mesh import TriMesh

#: Each round of collapses keeps this fraction of the quads; rotations and smoothing follow.
ROUND_KEEP = 0.8

#: Cost factor of collapsing a quad that fails the shape tests (they go first).
DEFECT_PRIORITY = 0.01

#: A candidate refused this many times in a round is not tried again in it.
MAX_TRIES = 2


class Simplifier:
    """The greedy simplification of one fine quad mesh (see :mod:`~layoutopt.layout.init.auto`).

    Parameters
    ----------
    mesh : TriMesh
        The surface.
    Xq : (n, 3) float64
        Vertices of the fine quad mesh.
    Q : (m, 4) int64
        Its quads.
    bound : float
        Bound on the surface-to-cage distance relative to the bounding-box diagonal.
    weights : CostWeights
        Collapse-cost weights.
    exact : bool
        Test candidates with the exact deviation (:class:`DeviationBounds`).
    name : str
        Shown in error messages.
    creases : CreaseRules, optional
        Feature-curve rules, their tagged fine vertices replacing ``Xq``.
    """

    def __init__(
        self,
        mesh: TriMesh,
        Xq: np.ndarray,
        Q: np.ndarray,
        bound: float,
        weights: CostWeights,
        exact: bool,
        name: str,
        creases: CreaseRules | None = None,
    ):
        self.name, self.w = name, weights
        diag = float(np.linalg.norm(mesh.V.max(axis=0) - mesh.V.min(axis=0)))
        self.bound = bound * diag
        self.shape = ShapeTests(mesh)
        self.project = self.shape.project
        self.dev = DeviationBounds(mesh, diag, self.bound, exact)
        self.creases = creases
        if creases is None:
            self.em = EditableQuadMesh(Xq, Q, self.project(Xq)[1])
        else:
            self.em = EditableQuadMesh(creases.X, Q, self.project(creases.X)[1], creases.T)
        self.caps = np.zeros((0, 5))  # rows: centre (3), reach, largest edge length
        self.snapshots: list[tuple] = []
        self.vver = [0] * len(self.em.X)
        self.counts = {
            "polychord_collapses": 0,
            "diagonal_collapses": 0,
            "doublets": 0,
            "rotations": 0,
            "refused": {"topology": 0, "capped": 0, "shape": 0, "deviation": 0},
            "bound_gap": 0.0,
        }
        if creases is not None:
            self.counts["crease_removals"] = 0
            self.counts["refused"]["crease"] = 0
        n_before = self.em.num_quads
        self.em.begin()
        if not self.em.remove_doublets(set(range(len(self.em.X)))):
            raise LayoutError(f"{name}: fine QuadriFlow mesh has a doublet that cannot be removed")
        self.em.commit()
        self.counts["doublets"] += n_before - self.em.num_quads
        # Quads of the fine mesh that fail the shape tests (a few, e.g. an edge whose straight
        # segment passes closer to another part of the surface) are collapsed first: their
        # projected arcs detour, and cross the arcs around once those have grown long. The
        # operations check what they change, so no new ones appear.
        alive = self.em.alive_quads()
        self.defective = set(np.array(alive)[self.misshapen(alive, range(len(self.em.X)))].tolist())
        self.refresh()

    # ------------------------------------------------------------------ tests of changed quads
    def _quad_array(self, quads: list[int]) -> np.ndarray:
        return np.array([self.em.quads[g] for g in quads], dtype=np.int64)

    def misshapen(self, quads, changed) -> np.ndarray:
        """Per quad of ``quads``: :meth:`ShapeTests.misshapen`, with the edges at the vertices
        ``changed`` tested for following the surface, and with feature curves
        :meth:`~layoutopt.layout.init.auto_creases.CreaseRules.wide_corners`."""
        quads = list(quads)
        if not quads:
            return np.zeros(0, bool)
        mask = np.zeros(len(self.em.X), bool)
        mask[list(changed)] = True
        Q = self._quad_array(quads)
        bad = self.shape.misshapen(self.em.X, self.em.N, Q, mask)
        if self.creases is not None:
            bad |= self.creases.wide_corners(self.em, Q)
        return bad

    def over_caps(self, quads) -> np.ndarray:
        """Per quad of ``quads``: :func:`over_caps` of the repairs' caps."""
        quads = list(quads)
        if not len(self.caps) or not quads:
            return np.zeros(len(quads), bool)
        return over_caps(self.em.X, self._quad_array(quads), self.caps)

    # ------------------------------------------------------------------ deviation bookkeeping
    def refresh(self) -> None:
        """Exact owners (:meth:`DeviationBounds.refresh`), recording how far the bounds drifted."""
        gap = self.dev.refresh(self.em)
        if gap is not None:
            self.counts["bound_gap"] = max(self.counts["bound_gap"], gap)

    def adopt(self, update: tuple) -> None:
        """Commit new owners of the affected vertices (after a committed transaction), and
        count the change of every vertex on the changed quads (:meth:`stamp`)."""
        self.defective -= self.em.touched
        self.dev.adopt(self.em, update)
        verts = set(self.em.touched_vertices)
        for g in self.em.touched:
            if self.em.quads[g] is not None:
                verts.update(self.em.quads[g])
        for v in verts:
            self.vver[v] += 1

    # ------------------------------------------------------------------ operations
    def _placements(self, op: tuple) -> list:
        """Candidate positions of the vertices an operation merges, best first: for a diagonal
        collapse the centroid of the merged vertex's new neighbours, then the diagonal's
        midpoint; for a polychord the midpoints of its edges. Projected onto the surface.
        Merges with a curve vertex take its place (:meth:`CreaseRules.merge`, none when
        refused); a removal along a curve has its retilings instead, each as it is and then
        with the outline vertices whose valence it changed relaxed (:meth:`_retile`)."""
        em, cr = self.em, self.creases
        if op[0] == "crease":
            return [(*tiling, relax) for tiling in cr.removal_tilings(em, op) for relax in (0, 1)]
        if op[0] == "diag":
            _, f, k = op
            q = em.quads[f]
            a, c = q[k], q[(k + 2) % 4]
            held = None if cr is None else cr.merge(em, a, c)
            if held is not None:
                return [{a: held}] if held is not False else []
            ring = sorted((em.neighbours(a) | em.neighbours(c)) - {a, c})
            C, N = self.project(np.stack([em.X[ring].mean(axis=0), 0.5 * (em.X[a] + em.X[c])]))
            return [{a: (C[0], N[0])}, {a: (C[1], N[1])}]
        ends = em.chord_positions(op[1])
        C, N = self.project(np.array(list(ends.values())))
        place = {v: (x, n) for v, x, n in zip(ends, C, N)}
        for g, e in op[1] if cr is not None else ():
            keep, gone = em.quads[g][e], em.quads[g][(e + 1) % 4]
            held = cr.merge(em, keep, gone)
            if held is False:
                return []
            if held is not None:
                place[keep] = held
        return [place]

    def _gone(self, op: tuple) -> set[int]:
        """The vertices an operation removes by merging (or, along a curve, by retiling)."""
        if op[0] == "crease":
            return {op[1], op[2]}
        if op[0] == "diag":
            return {self.em.quads[op[1]][(op[2] + 2) % 4]}
        return {self.em.quads[g][(e + 1) % 4] for g, e in op[1]}

    def _apply(self, op: tuple, place) -> bool:
        if op[0] == "crease":
            return self._retile(*place)
        if op[0] == "diag":
            _, f, k = op
            return self.em.collapse_diagonal(f, k, *next(iter(place.values())))
        return self.em.collapse_chord(op[1], place)

    def _retile(self, old: list[int], new: list[list[int]], relax: bool) -> bool:
        """Replace the quads ``old`` by ``new``; with ``relax``, move the untagged vertices of
        ``new`` whose valence changed to the mean of their neighbours on the surface (on a
        regular grid beside a curve the row of vertices next to it is straight, and every
        tiling leaves a corner of 180 degrees there); ``False`` when nothing would move."""
        em = self.em
        verts = sorted({v for q in new for v in q})
        before = [len(em.vf[v]) for v in verts]
        if not em.replace_quads(old, new):
            return False
        if not relax:
            return True
        moved = [
            v
            for v, b in zip(verts, before)
            if em.vf[v] and not self.creases.tagged(em, v) and len(em.vf[v]) != b
        ]
        if not moved:
            return False
        C, N = self.project(np.array([em.X[sorted(em.neighbours(v))].mean(axis=0) for v in moved]))
        for v, x, n in zip(moved, C, N):
            em.move(v, x, n)
        return True

    def attempt(self, op: tuple) -> tuple[float, tuple] | None:
        """Apply ``op`` at the first of its placements that is valid, well shaped and within
        the bound, and leave its transaction open: returns its deviation (absolute) and the
        owner update for :meth:`keep`, or ``None`` (nothing changed) when no placement passes.
        The cheap tests go first, the edge projections (:meth:`misshapen`) last."""
        em = self.em
        why = "topology"
        gone = self._gone(op) if self.creases is not None else set()
        for place in self._placements(op):
            em.begin()
            if not self._apply(op, place):
                em.rollback()
                continue
            if self.creases is not None and not self.creases.intact(em, gone):
                em.rollback()
                why = "crease"
                continue
            live = [g for g in em.touched if em.quads[g] is not None]
            if self.over_caps(live).any():
                em.rollback()
                why = "capped"
                break
            res = self.dev.after(self.em)
            if res is None:
                em.rollback()
                why = "deviation" if why != "shape" else why
                continue
            # a retiling moves no vertex but makes new edges between those of its quads
            changed = {v for g in live for v in em.quads[g]} if op[0] == "crease" else em.moved
            if self.misshapen(live, changed).any():
                em.rollback()
                why = "shape"
                continue
            return res
        self.counts["refused"][why] += 1
        return None

    def keep(self, op: tuple, update: tuple, before: int) -> None:
        """Commit the open transaction of :meth:`attempt` (``before``: the quad count then)."""
        em = self.em
        em.commit()
        self.adopt(update)
        if op[0] == "chord":
            key, quads = "polychord_collapses", len(op[1])
        else:
            key, quads = {"diag": ("diagonal_collapses", 1), "crease": ("crease_removals", 2)}[
                op[0]
            ]
        self.counts[key] += 1
        self.counts["doublets"] += before - em.num_quads - quads

    def stamp(self, op: tuple) -> tuple:
        if op[0] == "crease":
            return (self.vver[op[1]], self.vver[op[2]])
        if op[0] == "diag":
            _, f, k = op
            q = self.em.quads[f]
            return (self.vver[q[k]], self.vver[q[(k + 2) % 4]])
        return tuple(self.vver[self.em.quads[g][e]] for g, e in op[1])

    def alive(self, op: tuple) -> bool:
        if op[0] == "crease":
            return bool(self.em.vf[op[1]] and self.em.vf[op[2]])
        if op[0] == "diag":
            return self.em.quads[op[1]] is not None
        return all(self.em.quads[g] is not None for g, _ in op[1])

    # ------------------------------------------------------------------ the greedy loop
    def _chords(self) -> list[tuple]:
        """Polychord collapse candidates: rings that neither cross nor touch themselves."""
        em = self.em
        seen = set()
        out = []
        for f in em.alive_quads():
            for k in (0, 1):
                if (f, k) in seen:
                    continue
                ring = em.chord(f, k)
                for g, e in ring:
                    seen.add((g, e % 2))
                fs = [g for g, _ in ring]
                if len(set(fs)) != len(fs):
                    continue
                ends = [v for g, e in ring for v in (em.quads[g][e], em.quads[g][(e + 1) % 4])]
                if len(set(ends)) == len(ends):
                    out.append(("chord", tuple(ring)))
        return out

    def _candidates(self, quads) -> list[tuple]:
        em = self.em
        out = [("diag", f, k) for f in quads if em.quads[f] is not None for k in (0, 1)]
        if self.creases is not None:
            verts = {v for f in quads if em.quads[f] is not None for v in em.quads[f]}
            out += self.creases.removals(em, verts)
        return out

    def run(self, goal: int) -> None:
        """Rounds of collapses, each removing a fraction of the quads, then rotations and
        smoothing (which ends with an exact refresh of the owners); a snapshot before each."""
        em = self.em
        self.counts.setdefault("start_quads", em.num_quads)
        while em.num_quads > goal:
            self.snapshots.append((em.state(), list(self.vver)))
            done = self._collapse_round(max(goal, int(em.num_quads * ROUND_KEEP)))
            self._rotate()
            self._smooth()
            if not done:
                break
        for _ in range(2):
            self._rotate()
            self._smooth()

    def repair(self, caps: np.ndarray, goal: int) -> None:
        """Add edge-length caps and run again from the last snapshot none of whose quads break
        them (rounds before it would have run the same way, caps or not)."""
        self.caps = np.concatenate([self.caps, caps])
        keep = 0
        for i, (state, _) in enumerate(self.snapshots):
            self.em.restore(state)
            if self.over_caps(self.em.alive_quads()).any():
                break
            keep = i
        state, vver = self.snapshots[keep]
        del self.snapshots[keep:]
        self.em.restore(state)
        self.vver = list(vver)
        self.dev.forget()  # the tracked bounds belonged to the state left
        self.refresh()
        self.run(goal)

    def _collapse_round(self, stop_at: int) -> bool:
        """Collapse the cheapest candidates until ``stop_at`` quads; ``False`` when none is left."""
        em = self.em
        heap: list = []
        latest: dict = {}
        tick = 0

        def push(op, cost, full=False):
            nonlocal tick
            st = self.stamp(op)
            latest[op] = (st, full)
            heapq.heappush(heap, (cost, tick, st, full, op))
            tick += 1

        def push_all(ops):
            diag = [op for op in ops if op[0] == "diag"]
            for op, c in zip(diag, diagonal_costs(em, diag, self.w) if diag else ()):
                push(op, float(c) * (DEFECT_PRIORITY if op[1] in self.defective else 1.0))
            for op in ops:
                if op[0] == "chord":
                    push(op, chord_cost(em, op[1], self.w))
                elif op[0] == "crease":
                    push(op, self.creases.removal_cost(em, op))

        push_all(self._candidates(em.alive_quads()) + self._chords())
        refused: dict[int, set] = {}  # quad -> refused diagonal collapses of it
        tries: dict[tuple, int] = {}
        while heap and em.num_quads > stop_at:
            cost, _, st, full, op = heapq.heappop(heap)
            if latest.get(op) != (st, full) or not self.alive(op):
                continue
            if st != self.stamp(op):
                if op[0] != "chord":
                    push_all([op])
                continue
            before = em.num_quads
            res = self.attempt(op)
            if res is None:
                tries[op] = tries.get(op, 0) + 1
                if op[0] == "diag" and tries[op] < MAX_TRIES:
                    refused.setdefault(op[1], set()).add(op)
                latest.pop(op, None)
                continue
            if not full:
                # The deviation factor raised the cost: keep the collapse only if it still
                # beats the next candidate, else queue it again at its full cost.
                cost *= 1.0 + self.w.deviation * (res[0] / self.bound) ** 2
                if heap and cost > heap[0][0]:
                    em.rollback()
                    push(op, cost, full=True)
                    continue
            self.keep(op, res[1], before)
            latest.pop(op, None)
            changed = [g for g in em.touched if em.quads[g] is not None]
            # Refused candidates next to the change get another chance.
            verts = {v for g in changed for v in em.quads[g]}
            near = {g for v in verts for g in em.vf[v]}
            again = [r for g in near & refused.keys() for r in refused.pop(g)]
            push_all(self._candidates(changed) + [r for r in again if self.alive(r)])
        return em.num_quads <= stop_at

    # ------------------------------------------------------------------ rotations, smoothing
    def _rotate(self) -> None:
        """Rotate edges where that lowers ``sum (valence - 4)^2`` and keeps the edge short."""
        em = self.em
        for _ in range(2):
            changed = 0
            edges = {
                (min(q[i], q[(i + 1) % 4]), max(q[i], q[(i + 1) % 4]))
                for q in em.quads
                if q is not None
                for i in range(4)
            }
            for u, v in sorted(edges):
                if not em.vf[u] or not em.vf[v] or v not in em.neighbours(u):
                    continue
                best = self._best_rotation(u, v)
                if best is None:
                    continue
                turn, new_edge = best
                em.begin()
                ok = em.rotate_edge(u, v, turn)
                live = [g for g in em.touched if em.quads[g] is not None]
                if (
                    ok
                    and not self.over_caps(live).any()
                    and not self.misshapen(live, new_edge).any()
                ):
                    res = self.dev.after(self.em)
                    if res is not None:
                        em.commit()
                        self.adopt(res[1])
                        self.counts["rotations"] += 1
                        changed += 1
                        continue
                em.rollback()
            if not changed:
                break

    def _best_rotation(self, u: int, v: int) -> tuple[int, tuple[int, int]] | None:
        em = self.em
        fl, i = em.quad_with_edge(u, v)
        fr, j = em.quad_with_edge(v, u)
        L, R = em.quads[fl], em.quads[fr]
        a, b = L[(i + 2) % 4], L[(i + 3) % 4]
        c, d = R[(j + 2) % 4], R[(j + 3) % 4]
        val = {w: len(em.vf[w]) for w in (u, v, a, b, c, d)}
        if len(val) != 6 or val[u] < 4 or val[v] < 4:
            return None
        if self.creases is not None and self.creases.crease_edge(em, u, v):
            return None
        old = float(np.linalg.norm(em.X[u] - em.X[v]))

        def energy(p, s):
            e = sum((val[w] - 4) ** 2 for w in (u, v, p, s))
            e2 = (val[u] - 5) ** 2 + (val[v] - 5) ** 2 + (val[p] - 3) ** 2 + (val[s] - 3) ** 2
            return e2 - e

        best, gain = None, 0
        for turn, (p, s) in ((1, (a, c)), (-1, (b, d))):
            g = energy(p, s)
            if g < gain and np.linalg.norm(em.X[p] - em.X[s]) <= 1.25 * old:
                best, gain = (turn, (p, s)), g
        return best

    def _smooth(self, step: float = 0.5) -> None:
        """Tangential Laplacian relaxation on the surface; moves breaking the bound or folding a
        quad are undone."""
        em = self.em
        X, Qc, ids = em.arrays()
        used = np.unique(np.array([em.quads[g] for g in ids]))
        E = np.concatenate([Qc[:, [0, 1]], Qc[:, [1, 2]], Qc[:, [2, 3]], Qc[:, [3, 0]]])
        n = len(X)
        S = np.zeros((n, 3))
        np.add.at(S, E[:, 0], X[E[:, 1]])
        np.add.at(S, E[:, 1], X[E[:, 0]])
        deg = np.bincount(E.ravel(), minlength=n)[:, None]
        delta = S / deg - X
        N = em.N[used]
        delta -= np.einsum("ij,ij->i", delta, N)[:, None] * N
        Y, NY = self.project(X + step * delta)
        old, old_n = em.X[used].copy(), em.N[used].copy()
        if self.creases is not None:
            fix = self.creases.fixed(em)[used]
            Y[fix], NY[fix] = old[fix], old_n[fix]
        shape_before, caps_before = self.misshapen(ids, used), self.over_caps(ids)
        em.X[used], em.N[used] = Y, NY
        for v in used.tolist():
            self.vver[v] += 1
        for _ in range(4):
            self.refresh()
            bad_pts = np.flatnonzero(self.dev.d2 > self.bound**2)
            bad = (self.misshapen(ids, used) & ~shape_before) | (self.over_caps(ids) & ~caps_before)
            bad_quads = set(self.dev.owner[bad_pts].tolist()) | set(ids[bad].tolist())
            if not bad_quads:
                return
            verts = {v for g in bad_quads for v in em.quads[g]}
            # Undo the moves of the offending quads' corners and of their neighbours.
            verts |= {w for v in verts for w in em.neighbours(v)}
            idx = np.searchsorted(used, np.array(sorted(verts)))
            em.X[used[idx]], em.N[used[idx]] = old[idx], old_n[idx]
        em.X[used], em.N[used] = old, old_n
        self.refresh()

    def result(self) -> tuple[np.ndarray, np.ndarray]:
        X, Qc, _ = self.em.arrays()
        return X, Qc
