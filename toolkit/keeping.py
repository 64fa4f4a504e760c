"""What an edit keeps besides its own constraints: planted feet, the ground, objects.

Everything here is more rows of the paper's system (eq. 10), solved inside
its one alternation (Algorithm 1): no outer rounds of solves.

* **Contacts** (:func:`contact_rows`): a planted foot joint stays where it is
  *relative to its own run*: no slide, no lift while the run lasts. Where the
  edit says where the run is (nothing moves the body there, the user moves
  that foot, a whole-frame constraint covers the run) the run is held there
  by position rows. Where the place is the edit's business (between a turn
  and the rest of the chunk, the stances around a swing the user moves) the
  run is held by *links*, rows ``v_{k+1} - v_k = T_k (p_{k+1} - p_k)`` that
  join successive frames of the joint, and one height row (the up axis
  alone) at its middle frame: the whole run goes where the edit carries it,
  turned with the body, without a round of solves. Both are linear and lie
  inside the band of the normal matrix that is factored once.
* **Inequalities** (the ground, ``avoid``) and **object distances**
  (:class:`WorldRows`) are an active set inside the alternation: after each
  solve the vertices below the ground or inside an object get rows (a
  low-rank update of the factor), rows once added stay (passive when clear
  of the surface), and each row's target is shifted by what it left undone
  (a multiplier), so it ends exact.
* **Targets** (:class:`TargetCorrection`): the rows that keep things and the
  user's targets pull against each other, so a least-squares solution stops
  short of both; each iteration shifts them by the error left (the method
  of multipliers on ``U V = u``), alongside the bone-length dual.

:func:`solve_kept` runs the alternation until the bones, the targets, the
contacts and the world are all met, or the iterations run out (said in the
report: ``converged``).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .contacts import Contacts, stances
from .environment import Shape, at_distance_targets, distance_to
from .rotations import matrix_to_quat, quat_slerp, quat_to_matrix
from .solver import AndersonMixing, MotionLaplacianEditor, SolveResult

#: An inequality or distance is met within this fraction of the body's height.
TOLERANCE_FRACTION = 1e-4
#: A held contact is met within this fraction of the body's height.
CONTACT_FRACTION = 2e-4
#: The alternation goes on while a bone is off its length by more than this fraction.
BONE_FRACTION = 2e-3
#: A world row is shifted at most this fraction of the body's height past its surface.
CORRECTION_CAP = 0.05
#: A user's target is met within this fraction of its displacement.
TARGET_FRACTION = 2e-3
#: The target correction gives up after this many iterations without getting nearer.
STALL_ITERATIONS = 6
#: Iterations of a kept solve at most, whatever the settings ask (the bone iterations of
#: the settings are the floor).
MAX_KEPT_ITERATIONS = 100


@dataclass
class WorldRows:
    """Rows over graph vertices that keep them against a shape of the world, solved by
    :func:`solve_kept`: an inequality (:class:`OutsideRows`) or a distance
    (:class:`DistanceRows`). A new kind is one subclass with these three methods.

    Attributes
    ----------
    shape : Shape
    vertices : (m,) int
        Graph vertices (the editor's numbering) the rows may hold.
    margins : (m,) float
        For an inequality, how far outside the shape each vertex must stay
        (negative: it may be that far inside); for a distance, the length.
    name : str
        For the report (``"ground"``, an object's name).
    axes : (3,) float
        Which coordinates a row holds (the ground: its up axis alone; objects: all).
    cap : float
        The largest correction of a row (units).
    """

    shape: Shape
    vertices: np.ndarray
    margins: np.ndarray
    name: str
    axes: np.ndarray = field(default_factory=lambda: np.ones(3))
    cap: float = np.inf
    correction: np.ndarray = field(init=False)
    active: np.ndarray = field(init=False)

    #: Whether every row holds from the start (an equality) or joins when broken.
    starts_active = False

    def __post_init__(self):
        self.vertices = np.asarray(self.vertices, dtype=np.int64)
        self.margins = np.asarray(self.margins, dtype=np.float64)
        self.axes = np.asarray(self.axes, dtype=np.float64)
        self.correction = np.zeros(len(self.vertices))
        self.active = np.full(len(self.vertices), self.starts_active)

    def violation(self, V: np.ndarray) -> np.ndarray:
        """(m,) float: how far each vertex is from what its row asks (0: kept)."""
        raise NotImplementedError

    def step(self, V: np.ndarray, tol: float) -> tuple[bool, bool]:
        """Update the rows from the solution V (n, 3).

        Returns ``(added, unmet)``: rows were added (the factor changes), and
        some row is still off by more than ``tol`` (its target moves).
        """
        raise NotImplementedError

    def rows(self, V: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(vertices, targets, axes) of the active rows, targets from the solution V."""
        raise NotImplementedError


class OutsideRows(WorldRows):
    """Vertices kept outside a shape (the ground, an object to ``avoid``): an active set."""

    def violation(self, V: np.ndarray) -> np.ndarray:
        return self.shape.depth(V[self.vertices]) + self.margins

    def step(self, V: np.ndarray, tol: float) -> tuple[bool, bool]:
        depth = self.violation(V)
        new = ~self.active & (depth > tol)
        self.active |= new
        # the multiplier of an inequality: grows while the row is inside, shrinks (never below
        # zero) once the solution is clear of it; capped so that what cannot be kept (a contact
        # held inside an object) ends in a compromise instead of rows pushed ever farther
        self.correction = np.where(self.active, np.clip(self.correction + depth, 0.0, self.cap),
                                   0.0)
        unmet = self.active & ((depth > tol) | ((self.correction > 0) & (depth < -tol)))
        return bool(new.any()), bool(unmet.any())

    def rows(self, V: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A vertex inside is pulled out to its (corrected) offset surface, one outside is
        held where it is (passive)."""
        idx = np.flatnonzero(self.active)
        X = V[self.vertices[idx]]
        margin = self.margins[idx] + self.correction[idx]
        q, n = self.shape.nearest_surface(X)
        inside = self.shape.depth(X) + margin > 0
        t = np.where(inside[:, None], q + margin[:, None] * n, X)
        return self.vertices[idx], t, np.broadcast_to(self.axes, (len(idx), 3))


class DistanceRows(WorldRows):
    """Vertices kept at a distance from a shape (object ``distances``): equalities."""

    starts_active = True

    def violation(self, V: np.ndarray) -> np.ndarray:
        return np.abs(distance_to(self.shape, V[self.vertices]) - self.margins)

    def step(self, V: np.ndarray, tol: float) -> tuple[bool, bool]:
        err = distance_to(self.shape, V[self.vertices]) - self.margins
        self.correction = np.clip(self.correction - err, -self.cap, self.cap)
        return False, bool(np.abs(err).max(initial=0.0) > tol)

    def rows(self, V: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        idx = np.flatnonzero(self.active)
        X = V[self.vertices[idx]]
        t = at_distance_targets(self.shape, X, self.margins[idx] + self.correction[idx])
        return self.vertices[idx], t, np.broadcast_to(self.axes, (len(idx), 3))


class TargetCorrection:
    """Meets the user's moving targets, and the held contacts, though they pull on each other.

    The rows the edit keeps pull against the user's targets (and the targets
    against them), so the least-squares solution stops short of them. This
    shifts the targets the solver sees by the error that is left, at every
    iteration of the alternation (the method of multipliers: the error
    shrinks by the share of the pull the target does not win each time). It
    stops once every target is within :data:`TARGET_FRACTION` of its
    displacement (a held contact within ``CONTACT_FRACTION`` of the height),
    or when the error stops shrinking for :data:`STALL_ITERATIONS` (an unreachable
    target: the bones win, as the paper wants). A drag keeps the correction
    from one solve to the next.

    Parameters
    ----------
    rows : (m,) int
        Which base rows are corrected: the user's moving targets, the held contacts.
    vertices : (m,) int
    targets : (m, 3) float
    requested : (m, 3) float
        The displacements asked for (zero for a contact: met within the tolerance).
    limit : (m,) float, optional
        The largest correction of each row (default: 3 times its displacement).
    axes : (m, 3) float, optional
        The coordinates each row holds (a height row: the up axis alone).
    """

    def __init__(self, rows, vertices, targets, requested, limit=None, axes=None):
        self.rows = np.asarray(rows, dtype=np.int64)
        self.vertices = np.asarray(vertices, dtype=np.int64)
        self.targets = np.asarray(targets, dtype=np.float64)
        self.axes = np.ones_like(self.targets) if axes is None else \
            (np.asarray(axes, dtype=np.float64) > 0).astype(np.float64)
        self.allowed = TARGET_FRACTION * np.linalg.norm(requested, axis=1)
        self.limit = 3.0 * np.linalg.norm(requested, axis=1) if limit is None else \
            np.asarray(limit, dtype=np.float64)
        self.correction = np.zeros_like(self.targets)
        self.start()

    def start(self) -> None:
        """Begin a solve (the correction is kept)."""
        self.stalled = False
        self._misses = 0
        self._last_error = np.inf

    def warm_from(self, previous: "TargetCorrection") -> None:
        if np.array_equal(previous.vertices, self.vertices):
            self.correction = previous.correction.copy()

    def error(self, V: np.ndarray) -> np.ndarray:
        return (self.targets - V[self.vertices]) * self.axes

    def met(self, V: np.ndarray, tol: np.ndarray | float) -> bool:
        """Every target within its share of its displacement; a row that asks for none
        (a held contact, a fixed joint) within ``tol``."""
        limit = np.where(self.allowed > 0, self.allowed, tol)
        return bool(np.all(np.linalg.norm(self.error(V), axis=1) <= limit))

    def step(self, V: np.ndarray, settled: bool = True) -> None:
        """Shift the targets by the error of the solution V (n, 3).

        ``settled``: the rest of the system (the bone lengths) is met, so an
        error that no longer shrinks says the targets cannot be reached.
        """
        e = self.error(V)
        size = float(np.linalg.norm(e))
        if settled and size > 0.9 * self._last_error:
            self._misses += 1
            if self._misses >= STALL_ITERATIONS:
                self.stalled = True
                return
        else:
            self._misses = 0
        self._last_error = min(size, self._last_error)
        c = self.correction + e
        n = np.linalg.norm(c, axis=1)
        over = n > self.limit
        c[over] *= (self.limit[over] / n[over])[:, None]
        self.correction = c
        if over.any() and size > 0.9 * self._last_error:
            self.stalled = True     # pushed as far as it may go and no nearer: unreachable

    def apply(self, targets: np.ndarray) -> np.ndarray:
        out = targets.copy()
        out[self.rows] = self.targets + self.correction
        return out


@dataclass
class KeptSolve:
    """What :func:`solve_kept` did: iterations, active-set updates, rows, what is left."""

    result: SolveResult
    iterations: int
    updates: int                    # times rows were added to the factor
    rows: dict[str, int]
    worst: dict[str, float]
    converged: bool
    seconds: float = 0.0            # the whole alternation, row updates included
    unmet: list = field(default_factory=list)   # what was not met when it stopped
    factor_seconds: float = 0.0     # of ``seconds``: factoring (the first, low-rank updates)


def solve_kept(editor: MotionLaplacianEditor, verts: np.ndarray, targets: np.ndarray,
               weights: np.ndarray, keys: dict, world: list[WorldRows], weight: float,
               correction: TargetCorrection | None = None,
               track_energy: bool = False, warm: bool = False,
               iterations: int | None = None, contact_tolerance: np.ndarray | None = None
               ) -> KeptSolve:
    """The alternation with the base rows, the target correction and the world's active set.

    One solve per iteration: between solves the bone vectors and their dual
    are updated (the editor's :meth:`~MotionLaplacianEditor.advance`), the
    corrected targets moved (right-hand side only) and the world's new rows
    added (a low-rank update of the factor).

    Parameters
    ----------
    editor : MotionLaplacianEditor
    verts, targets, weights, keys
        The base constraint rows (the user's, held edges, contacts), as
        :meth:`MotionLaplacianEditor.set_constraints` takes them (``weights``
        (m,) or (m, 3)); ``keys`` are every rotation key (the user's
        constraints' Kabsch keys included: the rows that keep contacts and
        the world key nothing).
    world : list of WorldRows
    weight : float
        The weight of every world row.
    correction : TargetCorrection, optional
        The user's moving targets and the held contacts among the base rows
        (its ``correction`` is the warm start, and is updated).
    track_energy : bool
    warm : bool
        Start the bone alternation from the editor's last solve (a drag: the
        same graph, targets moved a little).
    iterations : int, optional
        At most this many iterations after the first solve (default: the
        settings' iterations, at least :data:`MAX_KEPT_ITERATIONS` while
        anything is left undone).
    contact_tolerance : (k,) float, optional
        Per corrected row, how near it must be met besides its share of the
        displacement (default :data:`CONTACT_FRACTION` of the height).

    Returns
    -------
    KeptSolve
    """
    t0 = time.perf_counter()
    tol = TOLERANCE_FRACTION * editor.height
    s = editor.settings
    cap = max(s.iterations, MAX_KEPT_ITERATIONS) if iterations is None else int(iterations)
    weights = np.asarray(weights, dtype=np.float64)
    weights = np.repeat(weights.reshape(-1, 1), 3, axis=1) if weights.ndim == 1 else weights
    if correction is not None:
        correction.start()
        ctol = CONTACT_FRACTION * editor.height if contact_tolerance is None \
            else contact_tolerance

    factoring = [0.0]

    def constrain(V):
        t = time.perf_counter()
        extra_v, extra_t, extra_a = _world_rows(world, V)
        base_t = targets if correction is None else correction.apply(targets)
        editor.set_constraints(np.concatenate([verts, extra_v]),
                               np.concatenate([base_t, extra_t]),
                               np.concatenate([weights, weight * extra_a]),
                               key_rotations=keys, kabsch_keys=False)
        factoring[0] += time.perf_counter() - t

    def retarget(V):
        extra_v, extra_t, _ = _world_rows(world, V)
        base_t = targets if correction is None else correction.apply(targets)
        editor.set_targets(np.concatenate([base_t, extra_t]))

    from .factor import single_thread_blas

    updates, converged = 0, True
    mixing = AndersonMixing()
    with single_thread_blas():
        constrain(editor.original)
        state = editor.begin(warm, track_energy)
        while True:
            V = state.V
            steps = [w.step(V, tol) for w in world]
            added = any(a for a, _ in steps)
            unmet = [w.name for w, (a, u) in zip(world, steps) if a or u]
            aim = correction is not None and not correction.stalled and \
                not correction.met(V, ctol)
            if aim:
                unmet.append("targets")
            # every bone as exact as the mean asks, to a margin: the written file's forward
            # kinematics has no slack for a bone the alternation left long
            loose = state.rde[-1] > s.tolerance or state.worst > BONE_FRACTION
            if loose:
                unmet.append("bone lengths")
            if not unmet:
                break
            if aim:
                correction.step(V, settled=not loose)
            if added:
                constrain(V)
                updates += 1
                mixing.reset()      # another system: the history says nothing of it
            elif aim or len(unmet) > loose:
                retarget(V)         # the targets moved (corrections, world rows)
            if state.iterations >= cap:
                # what was updated stays for the next solve that starts warm (a drag's next
                # mouse move goes on from here)
                converged = False
                break
            editor.advance(state)
            if s.dual:
                accelerate(mixing, state)
        result = editor.finish(state)
    V = result.vertices.reshape(-1, 3)
    worst: dict[str, float] = {}
    rows: dict[str, int] = {}
    for w in world:
        left = float(np.maximum(w.violation(V), 0.0).max(initial=0.0))
        worst[w.name] = max(worst.get(w.name, 0.0), left)
        rows[w.name] = rows.get(w.name, 0) + int(w.active.sum())
    return KeptSolve(result, state.iterations, updates, rows, worst, converged,
                     time.perf_counter() - t0, [] if converged else unmet, factoring[0])


def accelerate(mixing: AndersonMixing, state) -> None:
    """Anderson mixing of the bone alternation's state ``s`` (``mixing.x``: the state the last
    step started from). The target correction is left plain: mixed, its error no longer
    shrinks step by step, which is how an unreachable target is told apart."""
    g = state.s.ravel()
    if mixing.x is None or len(mixing.x) != len(g):
        mixing.reset()
        mixing.x = g.copy()
        return
    mixing.x = mixing.step(mixing.x, g)
    state.s = mixing.x.reshape(state.s.shape).copy()


def _world_rows(world: list[WorldRows], V: np.ndarray):
    vs, ts, axs = [np.zeros(0, dtype=np.int64)], [np.zeros((0, 3))], [np.zeros((0, 3))]
    for w in world:
        v, t, a = w.rows(V)
        vs.append(v)
        ts.append(t)
        axs.append(a)
    return np.concatenate(vs), np.concatenate(ts), np.concatenate(axs)


# ---------------------------------------------------------------- contacts
@dataclass(frozen=True)
class Anchor:
    """A frame whose whole body the edit moves rigidly: ``x -> R x + t``."""

    frame: int
    R: np.ndarray
    t: np.ndarray

    @property
    def still(self) -> bool:
        """No motion at all (a fixed frame, a held edge)."""
        return bool(np.array_equal(self.R, np.eye(3)) and not np.any(self.t))


def blended_transform(anchors: list[Anchor], frame: float) -> tuple[np.ndarray, np.ndarray]:
    """The rigid motion at ``frame``: the nearest anchors' on each side, blended in time.

    Rotations are slerped and translations interpolated linearly; before the
    first anchor or after the last, that anchor's; with none, the identity.
    """
    if not anchors:
        return np.eye(3), np.zeros(3)
    frames = np.array([a.frame for a in anchors])
    hi = int(np.searchsorted(frames, frame, side="left"))
    if hi == 0:
        return anchors[0].R, anchors[0].t
    if hi == len(anchors):
        return anchors[-1].R, anchors[-1].t
    a, b = anchors[hi - 1], anchors[hi]
    if a.still and b.still:          # the common case: held edges, fixed frames
        return np.eye(3), np.zeros(3)
    s = (frame - a.frame) / max(b.frame - a.frame, 1e-12)
    qa, qb = matrix_to_quat(a.R[None])[0], matrix_to_quat(b.R[None])[0]
    if np.dot(qa, qb) < 0:
        qb = -qb
    R = quat_to_matrix(quat_slerp(qa[None], qb[None], np.array([s])))[0]
    return R, (1 - s) * a.t + s * b.t


@dataclass
class PlantedRun:
    """One contact run kept by an edit (for the report and the viewer).

    A held run (``free`` False) sits at ``targets``; a free run is held to
    itself by links wherever the edit carries it, ``targets`` being where it
    was (moved with the blended motion of the body) for reference.
    """

    joint: int
    frames: tuple[int, int]
    displacement: np.ndarray      # (3,) how far the user moved it (zero: kept in place)
    held: np.ndarray              # (k,) frames held (user-constrained frames are the user's)
    targets: np.ndarray           # (k, 3) where they are held
    rotation: np.ndarray          # (3, 3) the body's turn the run was moved with
    free: bool = False            # held by links: its place is the edit's
    moved_by: int = -1            # the joint constraint whose displacement moved it (-1: none)


def runs_to_keep(contacts: Contacts, chunk: tuple[int, int]) -> list[tuple[int, int, int]]:
    """The contact runs ``(column, first, last)`` clipped to the chunk."""
    a, b = chunk
    out = []
    for i, s, e in contacts.runs():
        s, e = max(s, a), min(e, b)
        if s <= e:
            out.append((i, s, e))
    return out


@dataclass
class ContactRows:
    """The rows that keep the contacts of an edit (:func:`contact_rows`).

    Attributes
    ----------
    held : list of (frames (k,) int, joint, targets (k, 3))
        Position rows: runs whose place the edit says.
    free : list of (joint, frames (k,) int, height frame, height target (3,))
        Runs held by links between their successive frames and one height row.
    runs : list of PlantedRun
        Every run kept, held or free.
    """

    held: list = field(default_factory=list)
    free: list = field(default_factory=list)
    runs: list = field(default_factory=list)


def contact_rows(contacts: Contacts, P: np.ndarray, chunk: tuple[int, int],
                 anchors: list[Anchor], joint_constraints: list[tuple[int, int, int, np.ndarray]],
                 whole_frames: np.ndarray, carry: bool = False) -> ContactRows:
    """The rows that keep the contacts of an edit.

    * A run that no user constraint touches is held where it was (moved
      with the body by the ``anchors``).
    * A run of a foot whose joint the user moves inside it is held moved by
      the user's displacement (the whole contact goes with the foot).
    * The runs bounding a swing in which the user moves a joint of that foot
      are free: they stay planted (no slide, the original height) but land
      where the edit carries them, so the edited swing can reach its target.
    * A run that a whole-frame constraint covers moves rigidly with it (a
      ``rotate`` turns the planted foot with the body); a run between such
      frames is moved by the blend of their translations; when they turn the
      body, it is free (held to itself, where the turn carries it: the stance
      does not slide, the leg turns over it).

    Parameters
    ----------
    contacts : Contacts
        Detected on the whole original clip.
    P : (F, J, 3) float
        The original positions.
    chunk : (int, int)
        The edited frames.
    anchors : list of Anchor
        Rigid motions asked of whole frames, by frame.
    joint_constraints : list of (joint, first, last, displacement (3,))
        The user's constraints on single joints (a ``fixed`` one moves by zero).
    whole_frames : (F,) bool
        Frames the user constrains as a whole: no contact rows there.
    carry : bool
        Every run free (held to itself, where the edit carries it), except
        where user constraints on its joint say where it is: an edit of the
        whole clip's place (a loop, a stitch, a new path) moves every stance.

    Returns
    -------
    ContactRows
    """
    sides = {int(j): s for j, s in zip(contacts.joints, contacts.sides)}
    groups = stances(runs_to_keep(contacts, chunk), contacts.sides)
    moved: dict[int, tuple] = {}           # stance -> (the user's displacement, constraint)
    free_stances: set[int] = set()
    for k, (cj, c0, c1, disp) in enumerate(joint_constraints):
        if cj not in sides:
            continue
        mine = [g for g, (s, a, b, _) in enumerate(groups) if s == sides[cj]]
        hit = [g for g in mine if groups[g][1] <= c1 and groups[g][2] >= c0]
        if hit:
            for g in hit:
                moved.setdefault(g, (disp, k))
        elif np.any(disp):
            before = [g for g in mine if groups[g][2] < c0]
            after = [g for g in mine if groups[g][1] > c1]
            free_stances.update(before[-1:] + after[:1])
    out = ContactRows()
    for g, (side, _, _, members) in enumerate(groups):
        d, by = moved.get(g, (np.zeros(3), -1))
        for i, s, e in members:
            j = int(contacts.joints[i])
            frames = np.arange(s, e + 1)
            frames = frames[~whole_frames[frames]]
            own = np.zeros(len(frames), dtype=bool)
            for cj, c0, c1, _ in joint_constraints:
                if cj == j:
                    own |= (frames >= c0) & (frames <= c1)
            frames = frames[~own]
            if len(frames):
                _keep_run(P, j, (s, e), frames, anchors, d, carry or g in free_stances, out, by)
    return out


def move_runs(kept: ContactRows, joint_constraints) -> None:
    """Carry the held runs that user constraints move to those constraints' displacements now
    (a drag of a foot inside its contact: the rows keep their shape, only where they are)."""
    for run in kept.runs:
        if run.moved_by < 0:
            continue
        d = np.asarray(joint_constraints[run.moved_by][3], dtype=np.float64)
        if not np.array_equal(d, run.displacement):
            run.targets += d - run.displacement     # in place: the held rows share it
            run.displacement = d


def _keep_run(P, j, run, frames, anchors, d, free, out: ContactRows, by: int = -1) -> None:
    """Where one run of joint ``j`` is held (see :func:`contact_rows`), added to ``out``."""
    s, e = run
    inside = [x for x in anchors if s <= x.frame <= e]
    R, t = (inside[0].R, inside[0].t) if inside else \
        blended_transform(anchors, float(frames.mean()))
    targets = P[frames, j] @ R.T + t + d
    if not inside and np.abs(R - np.eye(3)).max() > 1e-9:
        free = True     # between a turn and the rest: where the turn carries it
    if free and not np.any(d):
        mid = len(frames) // 2
        out.free.append((j, frames, int(frames[mid]), targets[mid]))
        out.runs.append(PlantedRun(j, (s, e), d, frames, targets, R, free=True))
    else:
        out.held.append((frames, j, targets))
        out.runs.append(PlantedRun(j, (s, e), np.array(d, dtype=np.float64), frames, targets, R,
                                   moved_by=by if np.any(d) else -1))
