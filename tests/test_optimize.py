"""Optimizer: descent, validity of every accepted iterate, backtracking, resampling, checkpoints,
determinism."""

import dataclasses

import numpy as np
import pytest

from layoutopt.embedding.resample import collapse_samples, resample, sample_turn_angles
from layoutopt.energy.objective import Evaluation, Objective
from layoutopt.errors import EmbeddingError
from layoutopt.optimize.optimizer import AdamState, Optimizer, OptimizerConfig
from layoutopt.overlay.overlay import build_overlay


def run(emb, iterations, **kw):
    opt = Optimizer(emb, OptimizerConfig(iterations=iterations, **kw))
    opt.run()
    return opt


def test_energy_decreases_and_every_accepted_iterate_is_valid(sphere_cube):
    _, emb = sphere_cube
    opt = Optimizer(emb, OptimizerConfig(iterations=30))
    e0 = opt.last.evaluation.energy
    seen = []
    while opt.schedule.iteration < 30:
        rec = opt.step()
        if rec["accepted"]:
            seen.append(opt.last.embedding)
    assert opt.last.evaluation.energy < e0 - 0.02 * e0
    for e in seen[::5]:
        assert build_overlay(e).is_valid
    h = opt.history
    assert [r["iteration"] for r in h] == list(range(30))
    assert all(set(r["seconds"]) == {"embed", "eval", "backprop", "total"} for r in h)
    assert all(r["seconds"]["total"] >= r["seconds"]["embed"] for r in h)


class RejectFirst(Objective):
    """Declares the first ``n`` candidate embeddings invalid, to force backtracking."""

    def __init__(self, mesh, n):
        super().__init__(mesh)
        self.left = n

    def evaluate(self, emb, grad=True):
        if self.left > 0 and getattr(self, "armed", False):
            self.left -= 1
            return Evaluation(False, "forced")
        return super().evaluate(emb, grad)


class Climbing(Objective):
    """Adds a penalty that grows with every evaluation after the 6th: the steps descend, then
    climb."""

    calls = 0

    def evaluate(self, emb, grad=True):
        ev = super().evaluate(emb, grad)
        self.calls += 1
        return (
            dataclasses.replace(ev, energy=ev.energy + 0.05 * max(0, self.calls - 6))
            if ev.valid
            else ev
        )


def test_the_result_is_the_lowest_energy_iterate(sphere_cube):
    _, emb = sphere_cube
    opt = Optimizer(emb, OptimizerConfig(iterations=12), objective=Climbing(emb.mesh))
    e0 = opt.last.evaluation.energy
    opt.run(until_converged=False)
    energies = [r["energy"] for r in opt.history]
    k = int(np.argmin([e0, *energies])) - 1
    assert 0 <= k < len(energies) - 1  # descended first, climbed at the end
    assert opt.result.iteration == k and opt.result.evaluation.energy == min(e0, *energies)
    assert opt.result.embedding is not opt.last.embedding
    # the result is the iterate of that iteration, not a copy of the last one
    assert not np.array_equal(opt.result.embedding.nodes.bary, opt.last.embedding.nodes.bary)


def test_a_resumed_run_keeps_its_best_iterate(tmp_path, sphere_cube):
    _, emb = sphere_cube
    opt = Optimizer(emb, OptimizerConfig(iterations=8), objective=Climbing(emb.mesh))
    opt.run(until_converged=False, checkpoint=tmp_path)
    assert opt.result.embedding is not opt.last.embedding
    back = Optimizer.resume(tmp_path, emb.mesh, OptimizerConfig(iterations=8))
    assert back.result.iteration == opt.result.iteration
    assert back.result.embedding.to_dict() == opt.result.embedding.to_dict()


def test_invalid_step_is_rejected_and_retried_smaller(sphere_cube):
    _, emb = sphere_cube
    obj = RejectFirst(emb.mesh, 2)
    opt = Optimizer(emb, OptimizerConfig(iterations=3), objective=obj)
    before = opt.last.embedding
    obj.armed = True
    rec = opt.step()
    assert rec["accepted"] and rec["retries"] == 2
    assert rec["step"] == pytest.approx(OptimizerConfig().step_start / 4)
    assert opt.last.embedding is not before and build_overlay(opt.last.embedding).is_valid


def test_step_rejected_when_every_retry_fails(sphere_cube):
    _, emb = sphere_cube
    obj = RejectFirst(emb.mesh, 100)
    opt = Optimizer(emb, OptimizerConfig(iterations=3, max_backtracks=3), objective=obj)
    before, e_before = opt.last.embedding, opt.last.evaluation.energy
    obj.armed = True
    rec = opt.step()
    assert not rec["accepted"]
    assert opt.last.embedding is before and opt.last.evaluation.energy == e_before


class JumpInPatch(Objective):
    """Once armed, adds ``jump`` to the energy of every candidate that moved a node of patch 0's
    arcs, reported on one face of that patch whose term is ``face_share`` of the jump."""

    def __init__(self, mesh, jump, face_share):
        super().__init__(mesh)
        self.jump, self.face_share, self.start = jump, face_share, None

    def watched(self, emb):
        lay = emb.layout
        return np.unique(np.concatenate([lay.arcs[a] for a, _ in lay.patches[0]]))

    def evaluate(self, emb, grad=True):
        ev = super().evaluate(emb, grad)
        if self.start is None or not ev.valid:
            return ev
        w = self.watched(emb)
        if np.array_equal(emb.nodes.bary[w], self.start.nodes.bary[w]):
            return ev
        face = int(np.flatnonzero(ev.overlay.patch_of_face == 0)[0])
        stats = {**ev.stats, "worst_face": face, "worst_face_energy": self.face_share * self.jump}
        return dataclasses.replace(ev, energy=ev.energy + self.jump, stats=stats)


def test_an_energy_jump_in_one_face_holds_its_patch(sphere_cube):
    _, emb = sphere_cube
    obj = JumpInPatch(emb.mesh, jump=1e6, face_share=0.9)
    opt = Optimizer(emb, OptimizerConfig(iterations=3), objective=obj)
    obj.start = emb
    rec = opt.step()
    w = obj.watched(emb)
    assert rec["accepted"] and rec["retries"] == 1 and rec["held_nodes"] == len(w)
    assert rec["step"] == OptimizerConfig().step_start  # not halved
    moved = (opt.last.embedding.nodes.bary != emb.nodes.bary).any(axis=1)
    assert not moved[w].any() and moved.sum() > 0


def test_an_energy_jump_spread_over_faces_halves_the_step(sphere_cube):
    _, emb = sphere_cube
    obj = JumpInPatch(emb.mesh, jump=1e6, face_share=0.1)
    opt = Optimizer(emb, OptimizerConfig(iterations=3, max_backtracks=3), objective=obj)
    obj.start = emb
    rec = opt.step()
    assert not rec["accepted"] and rec["held_nodes"] == 0
    assert rec["step"] == pytest.approx(OptimizerConfig().step_start / 2**4)


def test_invalid_initial_embedding_is_refused(sphere_cube):
    _, emb = sphere_cube
    obj = RejectFirst(emb.mesh, 1)
    obj.armed = True
    with pytest.raises(EmbeddingError, match="initial embedding is invalid: forced"):
        Optimizer(emb, objective=obj)


def test_resampling_keeps_corners_and_arc_topology(sphere_cube):
    layout, emb = sphere_cube
    r = resample(emb, spacing=0.03)
    L = r.layout
    assert (L.num_corners, L.num_arcs, L.num_patches, L.genus) == (8, 12, 6, 0)
    corners = emb.node_positions()[layout.is_corner]
    assert np.allclose(r.node_positions()[L.is_corner], corners)
    assert L.num_samples > layout.num_samples
    assert all(len(a) >= 3 for a in L.arcs)  # every arc subdivided at least once
    assert build_overlay(r).is_valid
    # the arcs' embedded lengths barely change (samples sit on the old paths)
    assert r.paths.lengths.sum() == pytest.approx(emb.paths.lengths.sum(), rel=0.02)
    # collapsing with a large threshold keeps the corners and at least one sample per arc
    c, keep = collapse_samples(r, min_length=0.5)
    assert c.layout.num_corners == 8 and all(len(a) == 3 for a in c.layout.arcs)
    # the one kept is the middle sample of its arc
    assert {int(keep[a[1]]) for a in c.layout.arcs} == {int(a[len(a) // 2]) for a in L.arcs}
    assert build_overlay(c).is_valid
    assert np.array_equal(c.nodes.bary, r.nodes.bary[keep])
    assert collapse_samples(c, min_length=1e-6)[0] is c


def test_resampling_happens_on_schedule(sphere_cube):
    _, emb = sphere_cube
    opt = run(emb, 27)
    assert [r["iteration"] for r in opt.history if r["resampled"]] == [5, 25]
    nodes = [r["nodes"] for r in opt.history]
    assert nodes[5] > nodes[4]  # the first resampling adds samples


def test_checkpoint_resume_matches_uninterrupted_run(tmp_path, sphere_cube):
    _, emb = sphere_cube
    full = run(emb, 12)
    part = Optimizer(emb, OptimizerConfig(iterations=12, checkpoint_every=100))
    part.run(iterations=7, checkpoint=tmp_path)
    resumed = Optimizer.resume(tmp_path, emb.mesh, OptimizerConfig(iterations=12))
    resumed.run()
    assert [r["energy"] for r in resumed.history] == [r["energy"] for r in full.history]
    assert np.array_equal(resumed.last.embedding.nodes.bary, full.last.embedding.nodes.bary)


def test_same_inputs_give_identical_histories(sphere_cube):
    _, emb = sphere_cube
    a, b = run(emb, 8), run(emb, 8)
    strip = lambda h: [{k: v for k, v in r.items() if k != "seconds"} for r in h]  # noqa: E731
    assert strip(a.history) == strip(b.history)


def test_adam_direction_is_rotation_equivariant():
    cfg = OptimizerConfig()
    g = np.random.default_rng(0).normal(size=(5, 2))
    R = np.array([[0.0, -1.0], [1.0, 0.0]])
    a, b = AdamState.zeros(5), AdamState.zeros(5)
    for _ in range(3):
        da, db = a.direction(g, cfg), b.direction(g @ R.T, cfg)
    assert np.allclose(da @ R.T, db)
    assert np.allclose(np.linalg.norm(da, axis=1), 1.0, atol=1e-6)


def test_doubled_back_sample_is_collapsed(sphere_cube):
    _, emb = sphere_cube
    r = resample(emb, spacing=0.05)
    ang = sample_turn_angles(r)
    assert np.isnan(ang[r.layout.is_corner]).all()
    assert np.nanmin(ang) > 120  # the initial arcs are nearly straight
    # move the arc's first sample back past its corner: the arc then doubles back there
    prev, node, nxt = r.layout.arcs[0][:3]
    P = r.node_positions()
    back = r.mesh.face_frames[r.nodes.face[node], :2] @ (P[prev] - P[nxt])
    d = np.zeros((r.layout.num_nodes, 2))
    d[node] = back / np.linalg.norm(back) * 1.3 * np.linalg.norm(P[node] - P[prev])
    folded = r.moved(d)
    assert sample_turn_angles(folded)[node] < 30
    fixed, keep = collapse_samples(folded, min_length=0.0, min_angle=30)
    assert node not in keep and fixed.layout.num_nodes == r.layout.num_nodes - 1
