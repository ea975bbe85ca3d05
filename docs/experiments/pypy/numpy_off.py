"""EXPERIMENT (docs/experiments/pypy): numpy off the per-event paths, for PyPy (run.py --numpy-off).

Grid.height, width, size, is_free and check_free without reading the numpy
array (each read a cpyext crossing under PyPy), and Distances._compute as a
plain BFS into the same array (the same distances as scipy's: a BFS distance
is unique, so the digest is the same)."""
from array import array
from dirac.world import grid as gmod, distance as dmod

def _hw(self):
    hw = self.__dict__.get("_hw")
    if hw is None:
        hw = (int(self.free.shape[0]), int(self.free.shape[1]))
        object.__setattr__(self, "_hw", hw)
    return hw
gmod.Grid.height = property(lambda s: _hw(s)[0])
gmod.Grid.width = property(lambda s: _hw(s)[1])
gmod.Grid.size = property(lambda s: _hw(s)[0] * _hw(s)[1])
def is_free(self, cell):
    f = self.__dict__.get("_ff")
    if f is None:
        f = bytes(self.free.ravel().astype("uint8")); object.__setattr__(self, "_ff", f)
    return 0 <= cell < self.size and f[cell] == 1
gmod.Grid.is_free = is_free
def check_free(self, cell, what="cell"):
    row, col = self.coord(cell)
    if not self.is_free(cell):
        raise gmod.CellError(f"{what} {cell} (row {row}, col {col}) is on an obstacle")
    return cell
gmod.Grid.check_free = check_free

def _compute(self, goal):
    nbrs = self.grid.neighbor_table
    un = self.unreachable
    out = array(self.typecode, [un]) * self.grid.size
    out[goal] = 0
    frontier = [goal]
    d = 0
    while frontier:
        d += 1
        nxt = []
        for c in frontier:
            for x in nbrs[c]:
                if out[x] == un:
                    out[x] = d
                    nxt.append(x)
        frontier = nxt
    self.computed += 1
    return out
dmod.Distances._compute = _compute
