# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False, cdivision=True
"""The Boykov-Kolmogorov kernels of :mod:`dotpuzzle.subject.maxflow`, compiled when the package
is built (integers only, so exactly the cut the numba kernels found)."""
import numpy as np

from libc.stdint cimport int64_t, uint8_t

cdef int64_t FREE = -1, TERMINAL = -2, ORPHAN = -3


def build(Py_ssize_t n, const int64_t[::1] i, const int64_t[::1] j, const int64_t[::1] w):
    """CSR arcs, each undirected edge both ways with capacity ``w``; ``rev[a]`` is a's twin.

    A counting sort by tail (numpy's argsort of the ~500 000 arcs of a 320 px grid took
    longer than the cut).
    """
    cdef Py_ssize_t m = i.shape[0], k, v
    start_ = np.zeros(n + 1, np.int64)
    head_ = np.empty(2 * m, np.int64)
    cap_ = np.empty(2 * m, np.int64)
    rev_ = np.empty(2 * m, np.int64)
    cdef int64_t[::1] start = start_, head = head_, cap = cap_, rev = rev_
    cdef int64_t[::1] fill
    cdef int64_t a, b
    with nogil:
        for k in range(m):
            start[i[k] + 1] += 1
            start[j[k] + 1] += 1
        for v in range(n):
            start[v + 1] += start[v]
    fill = start_[:-1].copy()
    with nogil:
        for k in range(m):
            a = fill[i[k]]
            b = fill[j[k]]
            fill[i[k]] += 1
            fill[j[k]] += 1
            head[a] = j[k]
            head[b] = i[k]
            cap[a] = w[k]
            cap[b] = w[k]
            rev[a] = b
            rev[b] = a
    return start_, head_, cap_, rev_


cdef inline int64_t _root_distance(int64_t j, int64_t[::1] parent, const int64_t[::1] head,
                                   int64_t[::1] ts, int64_t[::1] dist, int64_t time) noexcept nogil:
    """Steps from j to a terminal (-1: its path ends at an orphan); marks the path."""
    cdef int64_t d = 0, k = j, a, left
    cdef bint ended = False
    while ts[k] != time:
        a = parent[k]
        d += 1
        if a == TERMINAL:
            ts[k] = time
            dist[k] = 1
            ended = True
            break
        if a < 0:
            return -1
        k = head[a]
    if not ended:
        d += dist[k]
    k = j
    left = d
    while ts[k] != time:
        ts[k] = time
        dist[k] = left
        left -= 1
        k = head[parent[k]]
    return d


def max_flow(const int64_t[::1] start, const int64_t[::1] head, int64_t[::1] cap,
             const int64_t[::1] rev, int64_t[::1] tr):
    """Boykov-Kolmogorov on the residual arcs ``cap`` and terminal residuals ``tr`` (> 0: from
    the source, < 0: to the sink), both changed; returns the source tree (a minimum cut's
    source side) as an array of bool."""
    cdef Py_ssize_t n = tr.shape[0]
    parent_ = np.full(n, FREE, np.int64)
    sink_ = np.asarray(tr) < 0
    cdef int64_t[::1] parent = parent_
    cdef uint8_t[::1] sink = sink_.view(np.uint8)
    cdef int64_t[::1] ts = np.zeros(n, np.int64)
    cdef int64_t[::1] dist = np.ones(n, np.int64)
    cdef int64_t[::1] queue = np.empty(n + 1, np.int64)              # active nodes, FIFO
    cdef uint8_t[::1] inq = (np.asarray(tr) != 0).view(np.uint8)
    cdef int64_t[::1] orphans = np.empty(n, np.int64)
    with nogil:
        _grow_augment_adopt(n, start, head, cap, rev, tr, parent, sink, ts, dist, queue, inq,
                            orphans)
    return (parent_ != FREE) & ~sink_


cdef void _grow_augment_adopt(Py_ssize_t n, const int64_t[::1] start, const int64_t[::1] head,
                              int64_t[::1] cap, const int64_t[::1] rev, int64_t[::1] tr,
                              int64_t[::1] parent, uint8_t[::1] sink, int64_t[::1] ts,
                              int64_t[::1] dist, int64_t[::1] queue, uint8_t[::1] inq,
                              int64_t[::1] orphans) noexcept nogil:
    cdef int64_t lo = 0, size = 0, time = 0, i = -1, v, a, j, bridge, b, k, count, into
    cdef int64_t o, best, nearest, d, residual
    cdef int side
    for v in range(n):
        if tr[v] != 0:
            parent[v] = TERMINAL
            queue[size] = v
            size += 1
    while True:
        if i < 0 or parent[i] == FREE:                      # the next active node
            i = -1
            while size > 0:
                v = queue[lo]
                lo = (lo + 1) % (n + 1)
                size -= 1
                inq[v] = False
                if parent[v] != FREE:
                    i = v
                    break
            if i < 0:
                break
        # growth: claim free neighbours; the first arc into the other tree is a path
        bridge = -1
        for a in range(start[i], start[i + 1]):
            residual = cap[rev[a]] if sink[i] else cap[a]
            if residual <= 0:                               # no residual the way flow goes
                continue
            j = head[a]
            if parent[j] == FREE:
                sink[j] = sink[i]
                parent[j] = rev[a]
                ts[j] = ts[i]
                dist[j] = dist[i] + 1
                if not inq[j]:
                    queue[(lo + size) % (n + 1)] = j
                    size += 1
                    inq[j] = True
            elif sink[j] != sink[i]:
                bridge = rev[a] if sink[i] else a           # from the source tree's side
                break
            elif ts[j] <= ts[i] and dist[j] > dist[i]:       # a shorter way to the root
                parent[j] = rev[a]
                ts[j] = ts[i]
                dist[j] = dist[i] + 1
        time += 1
        if bridge < 0:
            i = -1
            continue
        # augmentation: the bottleneck along root .. bridge .. root, pushed
        b = cap[bridge]
        k = head[rev[bridge]]
        while parent[k] != TERMINAL:
            b = min(b, cap[rev[parent[k]]])
            k = head[parent[k]]
        b = min(b, tr[k])
        k = head[bridge]
        while parent[k] != TERMINAL:
            b = min(b, cap[parent[k]])
            k = head[parent[k]]
        b = min(b, -tr[k])
        cap[bridge] -= b
        cap[rev[bridge]] += b
        count = 0
        for side in range(2):
            k = head[rev[bridge]] if side == 0 else head[bridge]
            while True:
                a = parent[k]
                if a == TERMINAL:
                    tr[k] += -b if side == 0 else b
                    if tr[k] == 0:
                        parent[k] = ORPHAN
                        orphans[count] = k
                        count += 1
                    break
                into = rev[a] if side == 0 else a            # the arc the flow took
                cap[into] -= b
                cap[rev[into]] += b
                if cap[into] == 0:
                    parent[k] = ORPHAN
                    orphans[count] = k
                    count += 1
                k = head[a]
        # adoption: a new parent in the orphan's tree, or it leaves the tree
        time += 1
        while count > 0:
            count -= 1
            o = orphans[count]
            best = -1
            nearest = (<int64_t>1) << 62
            for a in range(start[o], start[o + 1]):
                j = head[a]
                residual = cap[a] if sink[o] else cap[rev[a]]
                if sink[j] == sink[o] and parent[j] != FREE and residual > 0:
                    d = _root_distance(j, parent, head, ts, dist, time)
                    if 0 <= d < nearest:
                        best = a
                        nearest = d
            if best >= 0:
                parent[o] = best
                ts[o] = time
                dist[o] = nearest + 1
                continue
            parent[o] = FREE
            for a in range(start[o], start[o + 1]):
                j = head[a]
                if sink[j] != sink[o] or parent[j] == FREE:
                    continue
                residual = cap[a] if sink[o] else cap[rev[a]]
                if residual > 0 and not inq[j]:
                    queue[(lo + size) % (n + 1)] = j
                    size += 1
                    inq[j] = True
                if parent[j] >= 0 and head[parent[j]] == o:
                    parent[j] = ORPHAN
                    orphans[count] = j
                    count += 1
