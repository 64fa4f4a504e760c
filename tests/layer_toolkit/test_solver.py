"""The 3D+t graph, its Laplacian and the solver's edge cases, on the bundled walk (the CMU
skeleton: the zero offsets merged as in a CMU clip, checked on one too)."""
import numpy as np
import pytest
import scipy.sparse as sp

from motionlap.toolkit.bvh import read_bvh
from motionlap.toolkit.factor import BandedCholesky, LowRankUpdated, SparseLU, factorize
from motionlap.toolkit.graph import skeleton_graph, temporal_weights
from motionlap.toolkit.solver import MotionLaplacianEditor, SolverSettings


@pytest.fixture(scope="module")
def walk(bundled_walk):
    m = read_bvh(bundled_walk)
    return m, m.positions()[:120]


def check_zero_offsets_merged(m, P):
    g = skeleton_graph(m.skeleton, P)
    merged = {m.skeleton.names[j] for j in range(1, m.skeleton.num_joints)
              if g.joint_vertex[j] == g.joint_vertex[m.skeleton.parents[j]]}
    assert merged == {"LHipJoint", "RHipJoint", "LowerBack", "Neck", "LeftShoulder",
                      "RightShoulder", "LeftFingerBase", "RightFingerBase", "LThumb", "RThumb"}
    assert g.num_vertices == 28 and len(g.bones) == 27
    # every bone of the graph has a non-zero length in every frame
    vp = P[:, g.vertex_joint]
    assert np.linalg.norm(vp[:, g.bones[:, 1]] - vp[:, g.bones[:, 0]], axis=2).min() > 0.1
    # a tolerance above a bone's length merges that bone too
    shin = np.linalg.norm(m.skeleton.offsets[m.skeleton.index("LeftFoot")])
    assert skeleton_graph(m.skeleton, P, zero_tolerance=1.01 * shin).num_vertices < 28


def test_zero_offset_joints_are_merged(walk):
    check_zero_offsets_merged(*walk)


def test_zero_offset_joints_of_a_cmu_clip_are_merged(cmu_clip):
    m = read_bvh(cmu_clip("cmu_02_01_walk.bvh"))
    check_zero_offsets_merged(m, m.positions()[1:121])  # frame 0 is CMU's T-pose


def test_laplacian_structure_and_delta(walk):
    m, P = walk
    ed = MotionLaplacianEditor(m.skeleton, P)
    L = ed.L
    assert abs(L - L.T).max() == 0
    assert np.abs(np.asarray(L.sum(axis=1))).max() < 1e-12  # rows sum to zero
    assert np.allclose(L @ ed.original, ed.delta)
    # frame-major numbering: the normal matrix is banded, half-width 2 Jg
    coo = ed._A0.tocoo()
    assert np.abs(coo.row - coo.col).max() == 2 * ed.Jg


def test_temporal_weights_formula(walk):
    m, P = walk
    g = skeleton_graph(m.skeleton, P)
    V = P[:, g.vertex_joint]
    w = temporal_weights(V, alpha=10, beta=5)
    d = np.linalg.norm(np.diff(V, axis=0), axis=2)
    assert np.allclose(w, 1 + 10 * np.exp(-5 * d ** 2 / d.max() ** 2))
    assert w.min() == pytest.approx(1 + 10 * np.exp(-5)) and w.max() <= 11
    assert np.all(temporal_weights(V, uniform=True) == 1)
    # the planted foot has heavier temporal edges than the swinging hand
    foot, hand = g.joint_vertex[m.skeleton.index("LeftToeBase")], \
        g.joint_vertex[m.skeleton.index("RightHand")]
    assert w[:, foot].mean() > w[:, hand].mean()


def _edit(ed, frame, joint, offset, extra_fixed=(0,)):
    fixed = np.array([k * ed.Jg + i for k in extra_fixed for i in range(ed.Jg)], dtype=int)
    v = ed.vertex(frame, joint)
    verts = np.concatenate([fixed, [v]])
    targets = ed.original[verts].copy()
    targets[-1] += offset
    ed.set_constraints(verts, targets)
    return verts, targets


def test_moving_targets_reuses_the_factor(walk):
    m, P = walk
    ed = MotionLaplacianEditor(m.skeleton, P)
    verts, targets = _edit(ed, 60, "RightFoot", [0, 2, 0], extra_fixed=(0, 119))
    first = ed.factor
    r1 = ed.solve()
    targets[-1, 2] += 1.0
    ed.set_targets(targets)
    r2 = ed.solve()
    assert ed.factor is first
    assert np.abs(r2.vertices - r1.vertices).max() > 0.1
    assert r2.rde_history[-1] <= 1e-4


def test_adding_a_control_vertex_is_a_low_rank_update_equal_to_refactoring(walk):
    m, P = walk
    ed = MotionLaplacianEditor(m.skeleton, P)
    verts, targets = _edit(ed, 60, "RightFoot", [0, 2, 0], extra_fixed=(0, 119))
    base = ed.factor.base
    hand = ed.vertex(80, "LeftHand")
    v2 = np.concatenate([verts, [hand]])
    t2 = np.concatenate([targets, [ed.original[hand] + [1.0, 0, 0]]])
    ed.set_constraints(v2, t2)
    assert ed.factor.base is base and ed.factor.rank == 1  # no refactor
    low_rank = ed.solve().vertices
    fresh = MotionLaplacianEditor(m.skeleton, P)
    fresh.set_constraints(v2, t2)
    assert fresh.factor.rank == 0
    assert np.abs(fresh.solve().vertices - low_rank).max() < 1e-8
    # and removing it again (a downdate) gives back the first answer
    ed.set_constraints(verts, targets)
    back = ed.solve().vertices
    fresh2 = MotionLaplacianEditor(m.skeleton, P)
    fresh2.set_constraints(verts, targets)
    assert np.abs(fresh2.solve().vertices - back).max() < 1e-8


def test_factorizations_agree(walk):
    m, P = walk
    ed = MotionLaplacianEditor(m.skeleton, P)
    A = ed._A0 + sp.eye(ed.n)
    B = np.random.default_rng(0).normal(size=(ed.n, 3))
    x = factorize(A, "banded").solve(B)
    assert isinstance(factorize(A), BandedCholesky)
    assert np.abs(A @ x - B).max() < 1e-8
    assert np.abs(SparseLU(A).solve(B) - x).max() < 1e-8
    lr = LowRankUpdated(BandedCholesky(A))
    lr.add(5, 3.0)
    A2 = A + sp.csr_matrix(([3.0], ([5], [5])), shape=A.shape)
    assert np.abs(A2 @ lr.solve(B) - B).max() < 1e-8


def test_single_frame_clip(walk):
    m, P = walk
    ed = MotionLaplacianEditor(m.skeleton, P[:1])
    _edit(ed, 0, "RightHand", [0, 3, 0], extra_fixed=())
    r = ed.solve()
    assert np.isfinite(r.positions).all() and r.rde_history[-1] <= 1e-4


def test_unreachable_target_bone_lengths_win(walk):
    m, P = walk
    ed = MotionLaplacianEditor(m.skeleton, P, SolverSettings(iterations=200))
    h = m.skeleton.height()
    # pull the right hand two heights away from a frame whose body is fixed
    fixed = [ed.vertex(60, j) for j in ("Hips", "Spine", "Head", "LeftFoot", "RightFoot")]
    hand = ed.vertex(60, "RightHand")
    verts = np.array(fixed + [hand])
    targets = ed.original[verts].copy()
    targets[-1] += [2 * h, 0, 0]
    ed.set_constraints(verts, targets)
    r = ed.solve()
    assert np.isfinite(r.positions).all()
    assert r.rde_history[-1] <= 1e-3  # the body leans toward the target, its bones keep
    sk = m.skeleton
    chain, j = 0.0, sk.index("RightHand")
    while sk.names[j] != "Hips":
        chain += np.linalg.norm(sk.offsets[j])
        j = sk.parents[j]
    got = r.positions[60]
    assert np.linalg.norm(got[sk.index("RightHand")] - got[sk.index("Hips")]) <= chain * 1.001


def test_conflicting_constraints_and_merged_joints(walk):
    m, P = walk
    ed = MotionLaplacianEditor(m.skeleton, P)
    # LHipJoint is merged into Hips: constraining it constrains the Hips vertex
    assert ed.vertex(10, "LHipJoint") == ed.vertex(10, "Hips")
    v = ed.vertex(10, "LHipJoint")
    verts = np.array([v, v, ed.vertex(0, "Hips")])
    targets = np.stack([ed.original[v] + [1, 0, 0], ed.original[v] - [1, 0, 0],
                        ed.original[ed.vertex(0, "Hips")]])
    ed.set_constraints(verts, targets)
    r = ed.solve()
    assert np.isfinite(r.positions).all()
    # two equal-weight targets on one vertex: it lands between them
    assert np.linalg.norm(r.vertices.reshape(-1, 3)[v] - ed.original[v]) < 0.3


def test_bone_collapsing_to_zero_does_not_give_nan(walk):
    m, P = walk
    ed = MotionLaplacianEditor(m.skeleton, P)
    knee, ankle = ed.vertex(30, "RightLeg"), ed.vertex(30, "RightFoot")
    verts = np.array([knee, ankle, ed.vertex(0, "Hips")])
    # both ends of the shin asked to be at the same point
    targets = np.stack([ed.original[knee], ed.original[knee], ed.original[verts[2]]])
    ed.set_constraints(verts, targets, weights=[100.0, 100.0, 10.0])
    r = ed.solve()
    assert np.isfinite(r.positions).all()
    assert r.rde_history[-1] < 0.05


def test_no_constraints_gives_the_original_back(walk):
    m, P = walk
    ed = MotionLaplacianEditor(m.skeleton, P)
    r = ed.solve()
    assert np.abs(r.positions - P).max() < 1e-6 * m.skeleton.height()


def test_distance_constraint_is_met(walk):
    m, P = walk
    h = m.skeleton.height()
    ed = MotionLaplacianEditor(m.skeleton, P, SolverSettings(iterations=100),
                               distances=[(50, "LeftHand", 50, "RightHand", 0.1 * h)])
    _edit(ed, 0, "Hips", [0, 0, 0])
    r = ed.solve()
    d = np.linalg.norm(r.positions[50, m.skeleton.index("LeftHand")]
                       - r.positions[50, m.skeleton.index("RightHand")])
    assert d == pytest.approx(0.1 * h, rel=0.02)
    assert r.rde_history[-1] < 1e-4


def test_axis_factors_solve_each_axis_with_its_own_rows():
    """Rows on one axis (a height row) are a low-rank update of the factor the axes share,
    and more than a few are a factor of their own: both solve each axis's system exactly."""
    from motionlap.toolkit.factor import AxisFactors

    rng = np.random.default_rng(0)
    n = 60
    M = sp.random(n, n, density=0.05, random_state=1)
    A = sp.csr_matrix(M.T @ M + sp.eye(n))
    make = lambda d: factorize(A + sp.diags(d))  # noqa: E731
    diag = np.zeros((n, 3))
    diag[[3, 7], 1] = 5.0                       # the up axis holds two vertices more
    f = AxisFactors(make, diag, max_low_rank=4)
    assert f.factor_count == 1 and f.axes[0] is f.axes[2] and f.axes[1].rank == 2
    B = rng.normal(size=(n, 3))
    X = f.solve(B)
    for a in range(3):
        assert np.allclose((A + sp.diags(diag[:, a])) @ X[:, a], B[:, a])
    diag[10:20, 0] = 2.0                         # ten more on x: past the low rank, refactored
    f.update(diag)
    assert f.factor_count == 2
    X = f.solve(B)
    for a in range(3):
        assert np.allclose((A + sp.diags(diag[:, a])) @ X[:, a], B[:, a])


def test_anderson_mixing_converges_faster_than_the_plain_iteration():
    from motionlap.toolkit.solver import AndersonMixing

    rng = np.random.default_rng(2)
    Q, _ = np.linalg.qr(rng.normal(size=(40, 40)))
    G = Q @ np.diag(np.linspace(0.5, 0.97, 40)) @ Q.T   # a slow linear contraction
    c = rng.normal(size=40)
    fixed = np.linalg.solve(np.eye(40) - G, c)
    plain = np.zeros(40)
    mixed = np.zeros(40)
    aa = AndersonMixing(5)
    for _ in range(25):
        plain = G @ plain + c
        mixed = aa.step(mixed, G @ mixed + c)
    assert np.linalg.norm(mixed - fixed) < 1e-3 * np.linalg.norm(plain - fixed)
