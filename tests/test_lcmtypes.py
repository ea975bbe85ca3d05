"""The generated LCM bindings (`dirac_msgs`): complete, exact at the extremes, never stale.

Every check is driven by lcmtypes/*.lcm, so a new type is covered without editing this file.
"""
import importlib
import itertools
import re
import shutil
import struct
import subprocess
import zipfile
from pathlib import Path

import lcm
import pytest

import dirac_msgs

ROOT = Path(__file__).resolve().parents[1]
LCM_FILES = sorted((ROOT / "lcmtypes").glob("*.lcm"))
TYPES = [re.search(r"\bstruct\s+(\w+)", p.read_text()).group(1) for p in LCM_FILES]
PKG = Path(dirac_msgs.__file__).resolve().parent  # the installed package
LCM_PREFIX = Path(lcm.__file__).resolve().parents[1]  # site-packages of the lcm wheel

CELL_MAX = 1024 * 1024 - 1
TICK_BASE = 2**62
ROBOT_FIELDS = {"robot_id", "leader_id", "voter_id", "candidate_id", "super_leader_id",
                "members", "dead", "idle_robots", "declared", "done_robots", "home_robots"}
CELL_FIELDS = {"cell", "intent", "goal", "from_cell", "to_cell", "route", "dead_cells"}
TICK_FIELDS = {"tick", "committed_tick", "term", "super_term", "leader_term", "last_applied", "done_ticks", "stamp"}
# Array lengths at realistic sizes (a zone of a 10k-robot fleet, a robot in 9 zones...).
REAL_SIZES = {"n_zones": 9, "n_route": 32, "n_members": 1200, "n_states": 1200, "n_jobs": 500,
              "n_assignments": 500, "n_dead": 300, "n_idle": 1200,
              "n_declared": 300, "n_done": 500, "n_home": 1200}
SMALL = {k: 3 for k in REAL_SIZES}
INT_BITS = {"int8_t": 8, "int16_t": 16, "int32_t": 32, "int64_t": 64}


@pytest.fixture(autouse=True)
def lcm_gens_own_code():
    """These tests are about the generated code: run them without the faster
    codecs that ``dirac.protocol.wire`` puts on a few of its classes
    (``fastcodec``, tested against this code in tests/test_fastcodec.py)."""
    from dirac.protocol import fastcodec
    fastcodec.uninstall()
    yield
    fastcodec.install()


def cls_of(name):
    return getattr(dirac_msgs, name)


def int_value(typename, field, k, mode):
    """k = 16 * (array index) + field position: no two fields or elements are equal."""
    bits = INT_BITS[typename]
    lo, hi = -(2 ** (bits - 1)), 2 ** (bits - 1) - 1
    if mode == "max":
        return hi
    if mode == "min":
        return lo
    if field in ROBOT_FIELDS:  # ids around and beyond 9999
        return 9990 + k if bits == 32 else hi
    if field in CELL_FIELDS:
        return CELL_MAX - k
    if field in TICK_FIELDS:
        return TICK_BASE + k
    return hi - k % 100


def sample(name, mode="real", sizes=None, depth=0, index=0):
    """An instance of `name` with every field set; mode: real | max | min | small.
    `index` (its position in an enclosing array) varies robot ids, cells and ticks."""
    cls = cls_of(name)
    msg = cls()
    lengths = {d[0] for d in cls.__dimensions__ if d and isinstance(d[0], str)}
    for pos, (field, typename, dims) in enumerate(
            zip(cls.__slots__, cls.__typenames__, cls.__dimensions__)):
        if field in lengths:
            continue
        if dims is None:
            setattr(msg, field, scalar(typename, field, index, pos, mode, sizes, depth))
            continue
        assert len(dims) == 1, "multi-dimensional arrays: extend this test"
        n = dims[0] if isinstance(dims[0], int) else (sizes or REAL_SIZES).get(dims[0], 7)
        if isinstance(dims[0], str):
            setattr(msg, dims[0], n)
        if typename == "byte":
            setattr(msg, field, bytes((37 * i + 11 * depth) & 0xFF for i in range(n)))
        else:
            setattr(msg, field, [scalar(typename, field, i, pos, mode, sizes, depth)
                                 for i in range(n)])
    return msg


def scalar(typename, field, i, pos, mode, sizes, depth):
    if typename in INT_BITS:
        return int_value(typename, field, 16 * i + pos, mode)
    if typename == "boolean":
        return True
    if typename == "byte":
        return 0xFF
    if typename == "float":
        return {"max": 3.4028234663852886e38, "min": -3.4028234663852886e38}.get(mode, 0.75)
    if typename == "double":
        return {"max": 1.7976931348623157e308, "min": -5e-324}.get(mode, 0.1)
    if typename == "string":
        return "ünïcødé ✓ reason " * (1 if mode == "small" else 20)
    sub_sizes = sizes if depth == 0 else {k: 2 for k in REAL_SIZES}
    return sample(typename.split(".")[-1], mode, sub_sizes, depth + 1, i)


def plain(value):
    """Comparable form: structs as dicts, arrays (decoded as tuples) as lists."""
    if hasattr(value, "__slots__") and hasattr(value, "encode"):
        return {f: plain(getattr(value, f)) for f in value.__slots__}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def trailing_unchecked(msg):
    """Bytes at the end of msg's encoding that lcm-python reads without a length check."""
    field, typename, dims = msg.__slots__[-1], msg.__typenames__[-1], msg.__dimensions__[-1]
    value = getattr(msg, field)
    if typename == "string":
        return len(value.encode("utf-8")) + 1
    if typename == "byte" and dims:
        return len(value)
    if typename in INT_BITS or typename in ("boolean", "byte", "float", "double"):
        return 0
    last = value if dims is None else (value[-1] if value else None)
    return trailing_unchecked(last) if last is not None else 0


def strict_decode(cls, data):
    """What a transport must do: decode, then insist on the canonical encoding."""
    msg = cls.decode(data)
    if msg.encode() != data or not fixed_sizes_ok(msg):
        raise ValueError(f"{cls.__name__}: malformed or truncated message")
    return msg


def fixed_sizes_ok(msg):
    for field, typename, dims in zip(msg.__slots__, msg.__typenames__, msg.__dimensions__):
        value = getattr(msg, field)
        if dims and isinstance(dims[0], int) and len(value) != dims[0]:
            return False
        if typename.split(".")[-1] in TYPES:
            if not all(fixed_sizes_ok(v) for v in (value if dims else [value])):
                return False
    return True


def test_every_lcm_file_defines_one_dirac_msgs_struct_named_after_it():
    assert LCM_FILES, "no lcmtypes/*.lcm found"
    for path, name in zip(LCM_FILES, TYPES):
        text = path.read_text()
        assert re.search(r"^\s*package\s+dirac_msgs\s*;", text, re.M), path
        assert len(re.findall(r"\bstruct\s+\w+", text)) == 1, f"{path}: one struct per file"
        assert path.stem == name, f"{path}: file name must be <struct>.lcm"


@pytest.mark.parametrize("name", TYPES)
def test_generated_class_is_importable_from_installed_package(name):
    assert PKG.parent.name == "site-packages", f"dirac_msgs not installed: {PKG}"
    module = importlib.import_module(f"dirac_msgs.{name}")
    assert getattr(module, name) is cls_of(name)
    assert len(cls_of(name)._get_packed_fingerprint()) == 8


@pytest.mark.parametrize("mode", ["real", "max", "min"])
@pytest.mark.parametrize("name", TYPES)
def test_round_trip_extremes(name, mode):
    msg = sample(name, mode)
    data = msg.encode()
    back = cls_of(name).decode(data)
    assert plain(back) == plain(msg)
    assert back.encode() == data


def test_real_sizes_reach_the_extremes():
    snap = cls_of("zone_snapshot_t").decode(sample("zone_snapshot_t").encode())
    assert len(snap.states) == REAL_SIZES["n_states"] and len(snap.states[0].route) == 32
    ids = [s.robot_id for s in snap.states]
    assert min(ids) < 9999 < max(ids) and len(set(ids)) == len(ids)
    tick = cls_of("tick_t").decode(sample("tick_t").encode())
    assert min(tick.members) < 9999 < max(tick.members)
    cells = [s.cell for s in snap.states] + list(snap.states[0].route)
    assert CELL_MAX - 16 < max(cells) <= CELL_MAX
    assert min(s.tick for s in snap.states) >= TICK_BASE and snap.tick >= TICK_BASE


def test_out_of_range_values_are_refused_on_encode():
    msg = sample("agent_state_t", "small", SMALL)
    msg.robot_id = 2**31
    with pytest.raises(struct.error):
        msg.encode()


def test_fingerprints_are_distinct_and_checked():
    prints = {name: cls_of(name)._get_packed_fingerprint() for name in TYPES}
    assert len(set(prints.values())) == len(TYPES)
    data = {name: sample(name, "small", SMALL).encode() for name in TYPES}
    for a, b in itertools.permutations(TYPES, 2):
        with pytest.raises(ValueError):
            cls_of(b).decode(data[a])


@pytest.mark.parametrize("name", TYPES)
def test_truncated_data_raises(name):
    msg = sample(name, "small", SMALL)
    data = msg.encode()
    tail = trailing_unchecked(msg)
    for cut in range(len(data)):
        if cut < len(data) - tail:
            with pytest.raises(Exception):
                cls_of(name).decode(data[:cut])
        # lcm-python does not check the length of a trailing string / byte array
        # (test below); a strict decode must still refuse every truncation.
        with pytest.raises(Exception):
            strict_decode(cls_of(name), data[:cut])
    assert strict_decode(cls_of(name), data).encode() == data


TAIL_TYPES = [n for n in TYPES if trailing_unchecked(sample(n, "small", SMALL)) > 0]


@pytest.mark.xfail(strict=True, reason="lcm-python 1.5.3 reads a trailing string or byte "
                   "array with buf.read(n) unchecked: truncation there decodes silently; "
                   "receivers must decode strictly (see strict_decode)")
@pytest.mark.parametrize("name", TAIL_TYPES)
def test_truncated_tail_raises_in_plain_decode(name):
    data = sample(name, "small", SMALL).encode()
    with pytest.raises(Exception):
        cls_of(name).decode(data[:-1])


def test_installed_python_is_what_lcm_gen_makes_now(tmp_path):
    lcm_gen = LCM_PREFIX / "bin" / "lcm-gen"
    assert lcm_gen.exists(), f"lcm-gen not found at {lcm_gen}"
    # The same invocation as lcm_wrap_types (--python-no-init changes the imports).
    for path in LCM_FILES:
        subprocess.run([str(lcm_gen), "--python", "--python-no-init", "--ppath", str(tmp_path),
                        str(path)], check=True, capture_output=True)
    fresh = {p.name: p.read_bytes() for p in (tmp_path / "dirac_msgs").glob("*_t.py")}
    installed = {p.name: p.read_bytes() for p in PKG.glob("*_t.py")}
    assert sorted(fresh) == sorted(f"{n}.py" for n in TYPES)
    assert sorted(installed) == sorted(fresh), "installed types differ: reinstall (make venv)"
    stale = [n for n in fresh if fresh[n] != installed[n]]
    assert not stale, f"installed dirac_msgs is stale: {stale}; reinstall (make venv)"
    init = (PKG / "__init__.py").read_text()
    assert sorted(re.findall(r"^from \.(\w+) import \1$", init, re.M)) == sorted(TYPES)


def test_jar_holds_every_type():
    jar = PKG / "java" / "dirac_types.jar"
    if not jar.exists() and not (shutil.which("javac") and shutil.which("jar")):
        pytest.skip("no JDK (javac + jar): dirac_types.jar is not built; `make deps` installs one")
    assert jar.exists(), f"{jar} missing although a JDK is present: reinstall (make venv)"
    with zipfile.ZipFile(jar) as z:
        names = set(z.namelist())
        for name in TYPES:
            entry = f"dirac_msgs/{name}.class"
            assert entry in names, f"{entry} missing from {jar}"
            major = struct.unpack(">H", z.read(entry)[6:8])[0]
            assert major == 55, f"{entry}: class file version {major}, want 55 (--release 11)"


C_MAIN = r"""
#include <stdio.h>
%(includes)s
static void hex(const void *buf, int n) {
    for (int i = 0; i < n; i++) printf("%%02x", ((const unsigned char *)buf)[i]);
    printf("\n");
}
int main(void) {
    unsigned char buf[256];
    int32_t members[] = {0, 9999, 10000, 2147483647};
    dirac_msgs_tick_t t = {.zone = 32767, .leader_id = 10000, .term = 4611686018427387904LL,
        .tick = 4611686018427387905LL, .n_members = 4, .members = members};
    dirac_msgs_job_t j = {.job_id = 9223372036854775807LL, .cell = 1048575,
        .priority = -2147483647 - 1, .attempt = 3};
    int n = dirac_msgs_tick_t_encode(buf, 0, sizeof buf, &t);
    if (n != dirac_msgs_tick_t_encoded_size(&t)) return 2;
    hex(buf, n);
    n = dirac_msgs_job_t_encode(buf, 0, sizeof buf, &j);
    dirac_msgs_job_t k;
    if (dirac_msgs_job_t_decode(buf, 0, n, &k) != n || k.cell != 1048575) return 3;
    hex(buf, n);
    return 0;
}
"""


def test_installed_c_bindings_compile_link_and_match_python(tmp_path):
    cc = shutil.which("cc") or shutil.which("gcc")
    if not cc:
        pytest.skip("no C compiler (cc/gcc) on PATH")
    headers = sorted((PKG / "include").glob("dirac_msgs_*.h"))
    sources = sorted((PKG / "src").glob("dirac_msgs_*.c"))
    assert [h.stem for h in headers] == [f"dirac_msgs_{n}" for n in sorted(TYPES)]
    assert [s.stem for s in sources] == [h.stem for h in headers]
    assert sorted(p.stem for p in (PKG / "include" / "dirac_msgs").glob("*.hpp")) == sorted(TYPES)
    assert (LCM_PREFIX / "include" / "lcm" / "lcm_coretypes.h").exists()
    prog = tmp_path / "check_c"
    (tmp_path / "main.c").write_text(C_MAIN % {
        "includes": "\n".join(f'#include "{h.name}"' for h in headers)})
    lib = LCM_PREFIX / "lib"
    subprocess.run([cc, "-std=c99", "-Wall", "-o", str(prog), str(tmp_path / "main.c"),
                    *map(str, sources), f"-I{PKG / 'include'}", f"-I{LCM_PREFIX / 'include'}",
                    f"-L{lib}", "-llcm", f"-Wl,-rpath,{lib}"], check=True)
    out = subprocess.run([str(prog)], check=True, capture_output=True, text=True).stdout.split()
    tick = cls_of("tick_t").decode(bytes.fromhex(out[0]))
    assert (tick.zone, tick.leader_id, tick.term, tick.tick) == (32767, 10000, 2**62, 2**62 + 1)
    assert list(tick.members) == [0, 9999, 10000, 2**31 - 1]
    assert tick.encode().hex() == out[0]
    job = cls_of("job_t").decode(bytes.fromhex(out[1]))
    assert (job.job_id, job.cell, job.priority, job.attempt) == (2**63 - 1, CELL_MAX, -2**31, 3)
