"""Local search across robots on the final walks: hand the critical robot's cells to a neighbour.

After the polish every robot has its final walk. The *critical* robot ``c`` (the slowest; the
lower index of equals) tries to hand a block of its territory to a touching robot ``j`` (the
fastest neighbours first), after Tang and Ma's grow / deduplicate operators (LS-MCPP, "Large-scale
multi-robot coverage path planning via local search", AAAI 2024): ``j`` grows by the block and
``c`` drops it. The blocks tried (none holds ``c``'s start):

* ``"subtree"``: a subtree of the breadth-first tree of ``c``'s territory from its start, rooted
  at a cell touching ``j`` (a dead-end spur or a side room: ``c`` walks into it and back out,
  ``j`` may sweep it on its way); what is left of ``c``'s territory stays connected;
* ``"shift"`` and ``"border"``: a shifted geodesic border and a breadth-first block from ``j``'s
  side (:func:`planners.division.rebalance.shift_chunk`, :func:`planners.division.rebalance.border_chunk`);
* ``"cell"``: the 2 x 2 block (a mega cell of the fine grid) of ``c``'s cells around a cell
  touching ``j`` nearest ``j``'s start.

Block sizes start at the cells worth half the time gap between the two robots and halve, down
to single cells (subtrees: the nearest to each size, then the others up to twice the first
size, :data:`SUBTREES` at most). The part of ``c``'s territory cut off from its start goes
along; a move is tried only if ``j``'s new territory is 4-connected. Both robots' territories
are walked again (``walk_fn``, the planner's walk builders: ``c``'s by its own kind of walk,
``j``'s by its own and ``c``'s) and the move is kept when both new walks are faster than
``c``'s old one. When no block can go to ``j`` directly, the moves that left ``j`` too slow
(the :data:`FORWARDS` least slow) are tried once more with ``j`` handing a block on to a
touching robot ``k`` other than ``c`` (a *forward* move, the same kinds of block from ``j`` to
``k``), kept when all three new walks are faster than ``c``'s old one; then the next neighbour.

So the makespan never grows, cells only change owner (none is lost), and the territories stay
disjoint, 4-connected and hold their starts. The search repeats on the new critical robot until
it has no improving move or ``budget`` territory cells have been walked: the result is
deterministic and its running time bounded.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from coverage_envs.grid_map import FOUR_CONNECTED, Cell
from planners.division.rebalance import border_chunk, neighbours_of, padded_box, shift_chunk
from planners.paper.distances import NEIGHBOURS, set_distance
from planners.walks.portfolio import ScoredWalk

#: ``walk_fn(territory, start, robot, kinds)`` -> robot ``robot``'s walk of its new ``territory``;
#: ``kinds`` names the walk builders worth trying (keys of
#: :data:`planners.walks.portfolio.WALK_KINDS`): the current kinds of walk of the taker and the
#: giver for the robot that takes cells, the giver's own for the one that gives them.
MoveWalkFn = Callable[[np.ndarray, Cell, int, tuple[str, ...]], ScoredWalk]
#: Block sizes tried per neighbour and kind of block: the first, then halving (at least 1).
SIZES = 4
#: Moves that leave the taker too slow handed on to a third robot, per pair (the closest first).
FORWARDS = 2
#: Subtrees tried per pair at most.
SUBTREES = 8
#: Times closer than this count as equal.
EPS = 1e-9
#: The kinds of block, in the order they are tried.
BLOCKS = ("subtree", "shift", "border", "cell")


def _touching(mask: np.ndarray) -> np.ndarray:
    """Cells 4-adjacent to ``mask`` (``mask`` itself excluded)."""
    out = np.zeros_like(mask)
    out[1:, :] |= mask[:-1, :]
    out[:-1, :] |= mask[1:, :]
    out[:, 1:] |= mask[:, :-1]
    out[:, :-1] |= mask[:, 1:]
    return out & ~mask


def bfs_tree(territory: np.ndarray, start: Cell) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The breadth-first tree of ``territory`` from ``start``: ``(depth, parent, size)`` per flat
    cell (``depth`` -1 off the tree; ``parent`` the flat index of the first neighbour, in
    :data:`planners.paper.distances.NEIGHBOURS` order, one step nearer ``start``, -1 at the root
    and off the tree; ``size`` the cells of the subtree rooted there, 0 off the tree)."""
    rows, cols = territory.shape
    seed = np.zeros_like(territory)
    seed[start] = True
    dist = set_distance(territory, seed)
    on = territory & np.isfinite(dist)
    depth = np.where(on, dist, -1).astype(np.int64).ravel()
    parent = np.full(rows * cols, -1, dtype=np.int64)
    flat = np.arange(rows * cols).reshape(rows, cols)
    for dr, dc in reversed(NEIGHBOURS):  # the first neighbour in NEIGHBOURS order wins
        shifted = np.full((rows, cols), -2, dtype=np.int64)
        target = np.full((rows, cols), -1, dtype=np.int64)
        src_r = slice(max(dr, 0), rows + min(dr, 0))
        src_c = slice(max(dc, 0), cols + min(dc, 0))
        dst_r = slice(max(-dr, 0), rows + min(-dr, 0))
        dst_c = slice(max(-dc, 0), cols + min(-dc, 0))
        # shifted[r, c] = depth of the neighbour (r + dr, c + dc)
        shifted[dst_r, dst_c] = depth.reshape(rows, cols)[src_r, src_c]
        target[dst_r, dst_c] = flat[src_r, src_c]
        closer = on & (shifted == depth.reshape(rows, cols) - 1) & (shifted >= 0)
        parent[closer.ravel()] = target.ravel()[closer.ravel()]
    size = on.ravel().astype(np.int64)
    levels = depth.max(initial=0)
    order = np.argsort(-depth, kind="stable")
    counts = np.bincount(depth[depth > 0], minlength=levels + 1)
    at = 0
    for level in range(levels, 0, -1):
        cells = order[at : at + counts[level]]
        at += counts[level]
        np.add.at(size, parent[cells], size[cells])
    return depth, parent, size


def subtree(depth: np.ndarray, parent: np.ndarray, root: int) -> np.ndarray:
    """The flat mask of the subtree of :func:`bfs_tree` rooted at flat cell ``root``."""
    inside = np.zeros(depth.size, dtype=bool)
    inside[root] = True
    deeper = np.flatnonzero(depth > depth[root])
    deeper = deeper[np.argsort(depth[deeper], kind="stable")]
    levels = depth[deeper]
    bounds = np.searchsorted(levels, np.arange(depth[root] + 1, levels.max(initial=depth[root]) + 2))
    for lo, hi in itertools.pairwise(bounds):
        cells = deeper[lo:hi]
        inside[cells] = inside[parent[cells]]
    return inside


def subtree_chunks(own: np.ndarray, theirs: np.ndarray, start: Cell, sizes: Sequence[int]) -> list[np.ndarray]:
    """Subtrees (:func:`bfs_tree` of ``own`` from ``start``) rooted at cells touching ``theirs``:
    for each of ``sizes`` the one whose size is nearest it (the lower flat index of equals), then
    the others of at most twice the first size plus 2 cells, nearest the first size first;
    distinct, :data:`SUBTREES` at most."""
    depth, parent, size = bfs_tree(own, start)
    roots = np.flatnonzero((own & _touching(theirs)).ravel() & (depth > 0))
    chunks: list[np.ndarray] = []
    used: set[int] = set()
    if roots.size == 0:
        return chunks
    picks = [int(roots[_nearest(size[roots], want)]) for want in sizes]
    # Then the other roots whose subtrees are no larger than twice the first size, nearest it first.
    small = roots[size[roots] <= 2 * sizes[0] + 2]
    order = np.lexsort((small, np.abs(size[small] - sizes[0])))
    picks += [int(r) for r in small[order]]
    for root in picks:
        if root in used:
            continue
        used.add(root)
        chunks.append(subtree(depth, parent, root).reshape(own.shape))
        if len(chunks) == SUBTREES:
            break
    return chunks


def _nearest(values: np.ndarray, want: int) -> int:
    """Index of the entry of ``values`` nearest ``want`` (the first of equals)."""
    return int(np.argmin(np.abs(values - want)))


def cell_chunk(own: np.ndarray, theirs: np.ndarray, start: Cell, their_start: Cell) -> np.ndarray:
    """The cells of ``own`` (not ``start``) in the aligned 2 x 2 block around the cell of ``own``
    touching ``theirs`` nearest (Manhattan, then flat index) ``their_start``."""
    edge = own & _touching(theirs)
    edge[start] = False
    cells = np.argwhere(edge)
    chunk = np.zeros_like(own)
    if cells.size == 0:
        return chunk
    far = np.abs(cells[:, 0] - their_start[0]) + np.abs(cells[:, 1] - their_start[1])
    r, c = (int(v) for v in cells[int(np.argmin(far))])
    r0, c0 = r - r % 2, c - c % 2
    chunk[r0 : r0 + 2, c0 : c0 + 2] = own[r0 : r0 + 2, c0 : c0 + 2]
    chunk[start] = False
    return chunk


def _sizes(first: int) -> list[int]:
    """``first`` and its halvings, :data:`SIZES` of them at most, down to 1, distinct."""
    out: list[int] = []
    size = max(1, first)
    while len(out) < SIZES:
        if size not in out:
            out.append(size)
        if size == 1:
            break
        size = max(1, size // 2)
    return out


def candidate_moves(
    own: np.ndarray, theirs: np.ndarray, start: Cell, their_start: Cell, first: int
) -> list[tuple[str, np.ndarray]]:
    """The blocks of ``own`` that could go to ``theirs`` (module docstring), each as
    ``(kind, moved)``: ``moved`` the cells that change owner (the block and whatever it cuts off
    from ``start``), ``theirs | moved`` 4-connected; distinct, in the order of :data:`BLOCKS` and
    sizes (the caller crops the masks to the pair's bounding box)."""
    sizes = _sizes(first)
    chunks: list[tuple[str, np.ndarray]] = [("subtree", c) for c in subtree_chunks(own, theirs, start, sizes)]
    for size in sizes:
        chunks.append(("shift", shift_chunk(own, theirs, start, size)))
    for size in sizes:
        chunks.append(("border", border_chunk(own, theirs, start, size)))
    chunks.append(("cell", cell_chunk(own, theirs, start, their_start)))
    moves: list[tuple[str, np.ndarray]] = []
    seen: set[bytes] = set()
    for kind, chunk in chunks:
        if not chunk.any():
            continue
        parts, _ = ndimage.label(own & ~chunk, structure=FOUR_CONNECTED)
        moved = own & (parts != parts[start])
        key = np.packbits(moved).tobytes()
        if key in seen:
            continue
        seen.add(key)
        _, pieces = ndimage.label(theirs | moved, structure=FOUR_CONNECTED)
        if pieces == 1:
            moves.append((kind, moved))
    return moves


@dataclass
class _Search:
    """The state of one :func:`local_search`: territories, walks, the walk builders, the cells walked."""

    labels: np.ndarray
    starts: Sequence[Cell]
    walks: list[ScoredWalk]
    walk_fn: MoveWalkFn
    budget: int
    spent: int = 0

    def walk(self, territory: np.ndarray, robot: int, kinds: tuple[str, ...]) -> ScoredWalk:
        """Robot ``robot``'s walk of ``territory`` by ``walk_fn`` (its cells counted as spent)."""
        self.spent += int(np.count_nonzero(territory))
        return self.walk_fn(territory, self.starts[robot], robot, kinds)

    @property
    def exhausted(self) -> bool:
        return self.spent >= self.budget

    def moves(self, giver: int, taker: int) -> tuple[tuple[slice, slice], list[tuple[str, np.ndarray]]]:
        """The pair's bounding box and :func:`candidate_moves` from ``giver`` to ``taker`` (in it)."""
        times = [w.time for w in self.walks]
        own_full, theirs_full = self.labels == giver, self.labels == taker
        box = padded_box(own_full | theirs_full)
        own, theirs = own_full[box], theirs_full[box]
        offset = (box[0].start, box[1].start)
        start = (self.starts[giver][0] - offset[0], self.starts[giver][1] - offset[1])
        their_start = (self.starts[taker][0] - offset[0], self.starts[taker][1] - offset[1])
        per_cell = times[giver] / max(int(own.sum()), 1)
        first = int((times[giver] - times[taker]) / 2 / max(per_cell, 1e-9))
        return box, candidate_moves(own, theirs, start, their_start, first)

    def try_block(
        self, giver: int, taker: int, block: np.ndarray, limit: float
    ) -> tuple[bool, ScoredWalk, ScoredWalk | None]:
        """Walk the two new territories of ``block`` (cells of ``giver``) handed to ``taker``:
        the giver's by its own kind of walk, the taker's (only when the giver's beats ``limit``)
        by its own and the giver's. ``(kept, giver's walk, taker's walk or None)``; kept, and
        applied in place, when both walks beat ``limit``."""
        kinds = (self.walks[taker].kind, self.walks[giver].kind)
        walk_g = self.walk((self.labels == giver) & ~block, giver, kinds[1:])
        if walk_g.time >= limit:
            return False, walk_g, None
        walk_t = self.walk((self.labels == taker) | block, taker, kinds)
        if walk_t.time >= limit:
            return False, walk_g, walk_t
        self.labels[block] = taker
        self.walks[giver], self.walks[taker] = walk_g, walk_t
        return True, walk_g, walk_t

    def hand_over(self, critical: int, j: int, limit: float) -> str | None:
        """Try the moves from ``critical`` to ``j`` (then on from ``j`` to a third robot, for the
        moves that leave ``j`` too slow); the kind of the move kept, applied in place, or ``None``."""
        box, moves = self.moves(critical, j)
        over: list[tuple[float, int, np.ndarray, ScoredWalk, ScoredWalk]] = []
        for index, (kind, moved) in enumerate(moves):
            block = np.zeros_like(self.labels, dtype=bool)
            block[box] = moved
            kept, walk_c, walk_j = self.try_block(critical, j, block, limit)
            if kept:
                return kind
            if walk_j is not None:
                over.append((walk_j.time, index, block, walk_c, walk_j))
            if self.exhausted:
                return None
        for _, index, block, walk_c, walk_j in sorted(over, key=lambda o: (o[0], o[1]))[:FORWARDS]:
            if self.forward(critical, j, block, (walk_c, walk_j), limit):
                return "forward-" + moves[index][0]
            if self.exhausted:
                return None
        return None

    def forward(
        self, critical: int, j: int, moved: np.ndarray, pair: tuple[ScoredWalk, ScoredWalk], limit: float
    ) -> bool:
        """With ``moved`` handed from ``critical`` to ``j`` (their walks then ``pair``, ``j``'s
        too slow), ``j`` hands a block on to a touching robot other than ``critical``; kept (in
        place) when all three new walks beat ``limit``."""
        saved = self.labels.copy(), list(self.walks)
        self.labels[moved] = j
        self.walks[critical], self.walks[j] = pair
        for k in sorted(neighbours_of(self.labels, j), key=lambda r: (self.walks[r].time, r)):
            if k == critical or self.walks[k].time >= limit:
                continue
            box, moves = self.moves(j, k)
            for _, part in moves:
                block = np.zeros_like(moved)
                block[box] = part
                if self.try_block(j, k, block, limit)[0]:
                    return True
                if self.exhausted:
                    break
            if self.exhausted:
                break
        self.labels[...] = saved[0]
        self.walks[:] = saved[1]
        return False


def local_search(
    labels: np.ndarray,
    starts: Sequence[Cell],
    walks: list[ScoredWalk],
    walk_fn: MoveWalkFn,
    *,
    budget: int,
) -> tuple[np.ndarray, list[ScoredWalk], list[str]]:
    """Hand blocks of the critical robot's territory to its neighbours while that lowers its time.

    Args:
        labels: Territories (robot index per cell, ``-1`` elsewhere); each 4-connected and
            holding its robot's start.
        starts: The robots' starts.
        walks: Each robot's walk of its territory.
        walk_fn: :data:`MoveWalkFn`, a walk of a robot's new territory.
        budget: Territory cells walked in total, at most (the walk under way when it runs out
            is finished).

    Returns:
        ``(labels, walks, moves)``: the new territories, their walks, and the kind of block of
        each move kept (:data:`BLOCKS`, ``"forward-"`` before it for a move handed on to a
        third robot), in order.
    """
    search = _Search(np.array(labels, copy=True), starts, list(walks), walk_fn, budget)
    kept: list[str] = []
    while not search.exhausted and len(search.walks) > 1:
        times = np.array([w.time for w in search.walks])
        critical = int(np.argmax(times))  # the lower index of equals
        limit = float(times[critical]) - EPS
        kind = None
        for j in sorted(neighbours_of(search.labels, critical), key=lambda k: (times[k], k)):
            if times[j] >= limit:
                break
            kind = search.hand_over(critical, j, limit)
            if kind is not None or search.exhausted:
                break
        if kind is None:
            break
        kept.append(kind)
    return search.labels, search.walks, kept
