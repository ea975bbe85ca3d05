# EXPERIMENT ONLY (docs/experiments/pypy): a pure-Python stand-in for the scipy calls dirac makes.
import heapq
import numpy as np
def _lists(g):
    c = getattr(g, "_lists", None)
    if c is None:
        c = g._lists = (g.indptr.tolist(), g.indices.tolist(), g.data.tolist())
    return c
def dijkstra(g, directed=True, indices=None):
    ptr, idx, w = _lists(g)
    n = g.shape[0]
    ind = np.atleast_1d(indices).tolist()
    out = np.full((len(ind), n), np.inf)
    for k, s in enumerate(ind):
        d = [float("inf")] * n; d[s] = 0.0; h = [(0.0, s)]
        while h:
            du, u = heapq.heappop(h)
            if du > d[u]: continue
            for j in range(ptr[u], ptr[u+1]):
                v = idx[j]; nd = du + w[j]
                if nd < d[v]:
                    d[v] = nd; heapq.heappush(h, (nd, v))
        out[k] = d
    return out if np.ndim(indices) else out[0]
def breadth_first_order(g, src, directed=True, return_predecessors=True):
    ptr, idx, _ = _lists(g)
    n = g.shape[0]
    pred = [-9999] * n; seen = [False] * n; seen[src] = True
    order = [src]; i = 0
    while i < len(order):
        u = order[i]; i += 1
        for j in range(ptr[u], ptr[u+1]):
            v = idx[j]
            if not seen[v]:
                seen[v] = True; pred[v] = u; order.append(v)
    return np.array(order, dtype=np.int32), np.array(pred, dtype=np.int32)
