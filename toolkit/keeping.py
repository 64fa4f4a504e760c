"""What an edit keeps besides its own constraints: planted feet, the ground, objects.

* **Contacts** (:func:`contact_rows`): every contact run of a foot joint
  (:mod:`toolkit.contacts`) that the edit does not itself constrain becomes
  position rows holding the joint where it was, moved rigidly when whole-frame
  constraints (``rotate``, a pinned chunk edge, an all-joint ``offset``) move
  the body around it. A foot that the user moves inside one of its contacts
  takes the whole contact with it.
* **Inequalities** (the ground, ``avoid``) and **object distances** are
  solved by an active set (:func:`solve_kept`): solve, add rows for the
  vertices that went below the ground or into an object, solve again with
  the cached factor (a low-rank update when few rows change, else a
  refactor), until none is left. Each row is shifted by what its last solve
  left undone (so soft rows end exact), the user's moving targets likewise
  (:class:`TargetCorrection`), and the bone-length alternation goes on from
  one round to the next.

The rows of both go through :meth:`MotionLaplacianEditor.set_constraints`,
so the paper's system (eq. 10) is unchanged: these are more ``U`` rows.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .contacts import Contacts, stances
from .environment import Shape, at_distance_targets, distance_to, outside_targets
from .rotations import matrix_to_quat, quat_slerp, quat_to_matrix
from .solver import MotionLaplacianEditor, SolveResult

#: Rounds of the active set before giving up (each is one solve).
MAX_ROUNDS = 20
#: An inequality or distance is met within this fraction of the body's height.
TOLERANCE_FRACTION = 2e-5
#: Rounds go on while a bone is off its length by more than this fraction.
BONE_FRACTION = 2e-3
#: A world row is shifted at most this fraction of the body's height past its surface.
CORRECTION_CAP = 0.05
#: A user's target is met within this fraction of its displacement.
TARGET_FRACTION = 2e-3


@dataclass
class WorldRows:
    """Inequality and distance rows over graph vertices, solved by :func:`solve_kept`.

    Attributes
    ----------
    shape : Shape
    vertices : (m,) int
        Graph vertices (the editor's numbering) the rows may hold.
    margins : (m,) float
        For an inequality, how far outside the shape each vertex must stay
        (negative: it may be that far inside); for a distance, the length.
    kind : {"outside", "distance", "planted"}
        ``planted``: a floating contact run (``shape`` is a :class:`Ground`
        giving the up vector, ``margins`` unused, ``original`` its held
        positions): all its vertices move by one displacement, the mean the
        solution gives them along the ground.
    name : str
        For the report (``"ground"``, an object's name).
    """

    shape: Shape
    vertices: np.ndarray
    margins: np.ndarray
    kind: str
    name: str
    original: np.ndarray | None = None
    cap: float = np.inf             # the largest correction of a row (units)
    correction: np.ndarray = field(init=False)
    active: np.ndarray = field(init=False)
    shift: np.ndarray = field(init=False)   # a planted run's displacement

    def __post_init__(self):
        self.vertices = np.asarray(self.vertices, dtype=np.int64)
        self.margins = np.asarray(self.margins, dtype=np.float64)
        self.correction = np.zeros(len(self.vertices))
        self.active = np.full(len(self.vertices), self.kind == "distance")
        self.shift = np.zeros(3)

    def _planted_shift(self, V: np.ndarray) -> np.ndarray:
        d = (V[self.vertices] - self.original).mean(axis=0)
        return d - (d @ self.shape.up) * self.shape.up

    def violation(self, V: np.ndarray) -> np.ndarray:
        """(m,) float: how far each vertex is inside (``outside``) or off its length."""
        X = V[self.vertices]
        if self.kind == "outside":
            return self.shape.depth(X) + self.margins
        if self.kind == "planted":
            return np.linalg.norm(X - self.original - self.shift, axis=1)
        return np.abs(distance_to(self.shape, X) - self.margins)

    def step(self, V: np.ndarray, tol: float) -> bool:
        """Update the active rows from the solution V (n, 3); True if they changed."""
        X = V[self.vertices]
        if self.kind == "planted":
            # planted once, where the first solve (the run free) carries it; re-estimating
            # would only creep, the rows hold it where they were put
            if self.active.any():
                return False
            self.shift, self.active[:] = self._planted_shift(V), True
            return True
        if self.kind == "distance":
            err = distance_to(self.shape, X) - self.margins
            self.correction = np.clip(self.correction - err, -self.cap, self.cap)
            return bool(np.abs(err).max(initial=0.0) > tol)
        depth = self.shape.depth(X) + self.margins
        changed = False
        new = ~self.active & (depth > tol)
        if new.any():
            self.active |= new
            changed = True
        # a held vertex that the solution carries well clear needs no row any more
        release = self.active & (self.correction <= 0) & (depth < -10 * tol)
        if release.any():
            self.active &= ~release
            changed = True
        grow = self.active & (depth > tol)
        # capped: what cannot be kept (a contact held inside an object) ends in a compromise
        # instead of rows pushed ever farther
        self.correction = np.where(self.active, np.clip(self.correction + depth, 0.0,
                                                        self.cap), 0.0)
        return changed or bool(grow.any())

    def rows(self, V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(vertices, targets) of the active rows, targets from the current solution."""
        idx = np.flatnonzero(self.active)
        X = V[self.vertices[idx]]
        if self.kind == "planted":
            return self.vertices[idx], self.original[idx] + self.shift
        if self.kind == "distance":
            t = at_distance_targets(self.shape, X, self.margins[idx] + self.correction[idx])
        else:
            t = outside_targets(self.shape, X, self.margins[idx] + self.correction[idx])
        return self.vertices[idx], t


class TargetCorrection:
    """Meets the user's moving targets, and the held contacts, though they pull on each other.

    The rows the edit keeps pull against the user's targets (and the targets
    against them), so the least squares solution stops short of them (a
    swing foot moved while the other foot stays planted reaches 70% of the
    way on a CMU walk). This shifts the
    targets the solver sees by the error that is left, round after round (a
    fixed point: the error shrinks by the share of the pull the target does
    not win each time). It stops once every target is within
    :data:`TARGET_FRACTION` of its displacement, or when the error stops
    shrinking twice in a row (an unreachable target: the bones win, as the
    paper wants). A drag keeps the correction from one solve to the next.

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
    """

    def __init__(self, rows, vertices, targets, requested, limit=None):
        self.rows = np.asarray(rows, dtype=np.int64)
        self.vertices = np.asarray(vertices, dtype=np.int64)
        self.targets = np.asarray(targets, dtype=np.float64)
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
        return self.targets - V[self.vertices]

    def met(self, V: np.ndarray, tol: float) -> bool:
        return bool(np.all(np.linalg.norm(self.error(V), axis=1) <= self.allowed + tol))

    def step(self, V: np.ndarray, system_changed: bool = False) -> None:
        """Shift the targets by the error of the solution V (n, 3).

        ``system_changed``: the next solve also has other rows (the active set
        changed), so its error is no measure of progress.
        """
        e = self.error(V)
        size = float(np.linalg.norm(e))
        if size > 0.9 * self._last_error:
            self._misses += 1
            if self._misses >= 2:
                self.stalled = True
                return
        else:
            self._misses = 0
        self._last_error = np.inf if system_changed else size
        c = self.correction + e
        n = np.linalg.norm(c, axis=1)
        over = n > self.limit
        c[over] *= (self.limit[over] / n[over])[:, None]
        self.correction = c

    def apply(self, targets: np.ndarray) -> np.ndarray:
        out = targets.copy()
        out[self.rows] = self.targets + self.correction
        return out


@dataclass
class KeptSolve:
    """What :func:`solve_kept` did: rounds, rows and the worst violations left."""

    result: SolveResult
    rounds: int
    rows: dict[str, int]
    worst: dict[str, float]
    converged: bool
    seconds: float = 0.0            # every round's solve and row update


def solve_kept(editor: MotionLaplacianEditor, verts: np.ndarray, targets: np.ndarray,
               weights: np.ndarray, keys: dict, world: list[WorldRows], weight: float,
               correction: TargetCorrection | None = None,
               track_energy: bool = False, warm: bool = False,
               max_rounds: int | None = None, iterations: int | None = None) -> KeptSolve:
    """Solve with the base rows, then the active set of the world's rows.

    Parameters
    ----------
    editor : MotionLaplacianEditor
    verts, targets, weights, keys
        The base constraint rows (the user's, held edges, contacts), as
        :meth:`MotionLaplacianEditor.set_constraints` takes them; ``keys``
        are every rotation key (the user's constraints' Kabsch keys included:
        the rows that keep contacts and the world key nothing).
    world : list of WorldRows
    weight : float
        The weight of every world row.
    correction : TargetCorrection, optional
        The user's moving targets among the base rows, met by correcting them
        (its ``correction`` is the warm start, and is updated).
    track_energy : bool
    warm : bool
        Start the bone alternation from the editor's last solve (a drag: the
        same graph, targets moved a little).
    max_rounds : int, optional
        At most this many rounds (default :data:`MAX_ROUNDS`).
    iterations : int, optional
        Bone-length iterations per round (default: the settings').

    Returns
    -------
    KeptSolve
    """
    t0 = time.perf_counter()
    tol = TOLERANCE_FRACTION * editor.height
    V = editor.original
    rounds, converged, loose = 0, True, False
    if correction is not None:
        correction.start()
    while True:
        extra_v, extra_t = _world_rows(world, V)
        base_t = targets if correction is None else correction.apply(targets)
        editor.set_constraints(np.concatenate([verts, extra_v]),
                               np.concatenate([base_t, extra_t]),
                               np.concatenate([weights, np.full(len(extra_v), weight)]),
                               key_rotations=keys, kabsch_keys=False)
        # a loose bone (see below) asks for the iterations the mean RDE would skip
        result = editor.solve(iterations, track_energy=track_energy,
                              warm_start=warm or rounds > 0, tolerance=0.0 if loose else None)
        rounds += 1
        V = result.vertices.reshape(-1, 3)
        changed = [w.step(V, tol) for w in world]
        aim = correction is not None and not correction.stalled and not correction.met(V, tol)
        # every bone as exact as the mean asks, to a margin: the written file's forward
        # kinematics has no slack for a bone the alternation left long
        loose = editor.worst_length_error(V) > BONE_FRACTION
        if not any(changed) and not aim and not loose:
            break
        if aim:   # also when the rounds run out: the next solve of a drag starts nearer
            correction.step(V, any(changed))
        if rounds >= (max_rounds or MAX_ROUNDS):
            converged = False
            break
    worst: dict[str, float] = {}
    rows: dict[str, int] = {}
    for w in world:
        left = float(np.maximum(w.violation(V), 0.0).max(initial=0.0))
        worst[w.name] = max(worst.get(w.name, 0.0), left)
        rows[w.name] = rows.get(w.name, 0) + int(w.active.sum())
    return KeptSolve(result, rounds, rows, worst, converged, time.perf_counter() - t0)


def _world_rows(world: list[WorldRows], V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    vs, ts = [np.zeros(0, dtype=np.int64)], [np.zeros((0, 3))]
    for w in world:
        v, t = w.rows(V)
        vs.append(v)
        ts.append(t)
    return np.concatenate(vs), np.concatenate(ts)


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
    """One contact run kept by an edit (for the report and the viewer)."""

    joint: int
    frames: tuple[int, int]
    displacement: np.ndarray      # (3,) how far the user moved it (zero: kept in place)
    held: np.ndarray              # (k,) frames held (user-constrained frames are the user's)
    targets: np.ndarray           # (k, 3) where they are held
    rotation: np.ndarray          # (3, 3) the body's turn the run was moved with


def runs_to_keep(contacts: Contacts, chunk: tuple[int, int]) -> list[tuple[int, int, int]]:
    """The contact runs ``(column, first, last)`` clipped to the chunk."""
    a, b = chunk
    out = []
    for i, s, e in contacts.runs():
        s, e = max(s, a), min(e, b)
        if s <= e:
            out.append((i, s, e))
    return out


def contact_rows(contacts: Contacts, P: np.ndarray, chunk: tuple[int, int],
                 anchors: list[Anchor], joint_constraints: list[tuple[int, int, int, np.ndarray]],
                 whole_frames: np.ndarray):
    """The rows that keep the contacts of an edit.

    * A run that no user constraint touches is held where it was (moved
      with the body by the ``anchors``).
    * A run of a foot whose joint the user moves inside it is held moved by
      the user's displacement (the whole contact goes with the foot).
    * The runs bounding a swing in which the user moves a joint of that foot
      float: they stay planted (no slide, the original height) but land
      where the edit carries them, so the edited swing can reach its target.
    * A run that a whole-frame constraint covers moves rigidly with it (a
      ``rotate`` turns the planted foot with the body); a run between such
      frames is moved by the blend of their translations, but released when
      they turn the body (the slerped turn has no planted place to agree
      with).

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

    Returns
    -------
    rows : list of (frames (k,) int, joint, targets (k, 3))
    kept : list of PlantedRun
        The held runs (floating ones are reported by their rows).
    floating : list of (joint, frames (k,) int, originals (k, 3))
        Runs planted where the solution carries them along the ground.
    released : list of (joint, (first, last))
        Runs not kept: between a turn and the rest of the chunk.
    """
    sides = {int(j): s for j, s in zip(contacts.joints, contacts.sides)}
    groups = stances(runs_to_keep(contacts, chunk), contacts.sides)
    moved: dict[int, np.ndarray] = {}      # stance -> the user's displacement
    floating_stances: set[int] = set()
    for cj, c0, c1, disp in joint_constraints:
        if cj not in sides:
            continue
        mine = [g for g, (s, a, b, _) in enumerate(groups) if s == sides[cj]]
        hit = [g for g in mine if groups[g][1] <= c1 and groups[g][2] >= c0]
        if hit:
            for g in hit:
                moved.setdefault(g, disp)
        elif np.any(disp):
            before = [g for g in mine if groups[g][2] < c0]
            after = [g for g in mine if groups[g][1] > c1]
            floating_stances.update(before[-1:] + after[:1])
    rows, kept, floating, released = [], [], [], []
    for g, (side, _, _, members) in enumerate(groups):
        d = moved.get(g, np.zeros(3))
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
                _keep_run(P, j, (s, e), frames, anchors, d, g in floating_stances,
                          rows, kept, floating, released)
    return rows, kept, floating, released


def _keep_run(P, j, run, frames, anchors, d, floats, rows, kept, floating, released) -> None:
    """Where one run of joint ``j`` is held (see :func:`contact_rows`), appended to the lists."""
    s, e = run
    inside = [x for x in anchors if s <= x.frame <= e]
    R, t = (inside[0].R, inside[0].t) if inside else \
        blended_transform(anchors, float(frames.mean()))
    if not inside and not np.allclose(R, np.eye(3), atol=1e-9):
        # between a turn and the rest: the slerped frames turn the body under the
        # foot, no planted place agrees with them; the turn wins, as it did
        released.append((j, (s, e)))
    elif floats and not np.any(d):
        # planted where the edit carries it along the ground: across the edited swing
        floating.append((j, frames, P[frames, j] @ R.T + t))
    else:
        targets = P[frames, j] @ R.T + t + d
        rows.append((frames, j, targets))
        kept.append(PlantedRun(j, (s, e), d, frames, targets, R))
