# EXPERIMENT ONLY: a pure-Python stand-in for the scipy calls dirac uses, to time PyPy.
import numpy as np
class csr_matrix:
    def __init__(self, arg, shape):
        data, (rows, cols) = arg
        data = np.asarray(data, dtype=np.float64); rows = np.asarray(rows, dtype=np.int64); cols = np.asarray(cols, dtype=np.int64)
        n = shape[0]
        order = np.lexsort((cols, rows))
        rows, cols, data = rows[order], cols[order], data[order]
        # sum duplicates
        if len(rows):
            key = rows * shape[1] + cols
            uniq, start = np.unique(key, return_index=True)
            data = np.add.reduceat(data, start) if len(start) else data
            rows, cols = rows[start], cols[start]
        self.indptr = np.zeros(n + 1, dtype=np.int32)
        np.add.at(self.indptr, rows + 1, 1)
        self.indptr = np.cumsum(self.indptr).astype(np.int32)
        self.indices = cols.astype(np.int32); self.data = data; self.shape = shape
    def tocsr(self):
        return self
