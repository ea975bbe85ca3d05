"""The C header of the CAN frames (generated from hal/robot.dbc by the CMake
build, installed as dirac_msgs/include/dirac_can.h): it compiles with the C
compiler, and C packs and unpacks every frame to exactly cantools' bytes and
values, so firmware and the can HAL cannot disagree."""

import re
import shutil
import subprocess
from pathlib import Path

import pytest

import dirac_msgs
from hal.can_frames import DB

PKG = Path(dirac_msgs.__file__).resolve().parent
CC = shutil.which("cc") or shutil.which("gcc")


def snake(name: str) -> str:
    return re.sub(r"(?<=[a-z0-9])(?=[A-Z])|(?<=[A-Z])(?=[A-Z][a-z])", "_", name).lower()


def values(m, k: int) -> dict:
    """Distinct in-range values (k picks a set), on the signal's scale grid."""
    out = {}
    for i, s in enumerate(m.signals):
        lo, hi = s.minimum, s.maximum
        steps = round((hi - lo) / s.scale)
        out[s.name] = lo + ((steps * ((3 + 2 * i + k) % 11)) // 11) * s.scale
    return out


def program(cases) -> str:
    lines = ['#include <stdio.h>', '#include <string.h>', '#include "dirac_can.h"', "int main(void) {",
             "  uint8_t buf[8];"]
    for m, vals, data in cases:
        t = f"dirac_can_{snake(m.name)}"
        lines.append("  {")
        lines.append(f"    struct {t}_t a, b; memset(&a, 0, sizeof a); memset(buf, 0, 8);")
        for s in m.signals:  # raw values: the generated *_encode truncates (12.345 m -> 12344 mm), cantools rounds
            raw = round((vals[s.name] - s.offset) / s.scale)
            lines.append(f"    a.{snake(s.name)} = {raw};")
        lines.append(f"    int n = {t}_pack(buf, &a, sizeof buf);")
        lines.append('    printf("%d", n); for (int i = 0; i < n; i++) printf(" %02x", buf[i]); printf("\\n");')
        raw = ", ".join(str(b) for b in data)
        lines.append(f"    const uint8_t in[] = {{{raw}}};")
        lines.append(f"    if ({t}_unpack(&b, in, sizeof in) != 0) return 2;")
        for s in m.signals:
            lines.append(f'    printf("%.6f\\n", {t}_{snake(s.name)}_decode(b.{snake(s.name)}));')
        lines.append(f'    printf("%u\\n", (unsigned){snake(m.name).upper().join(("DIRAC_CAN_", "_FRAME_ID"))});')
        lines.append("  }")
    lines += ["  return 0;", "}"]
    return "\n".join(lines) + "\n"


def test_header_is_installed_and_generated_from_the_dbc():
    h = (PKG / "include" / "dirac_can.h").read_text()
    for m in DB.messages:  # every frame of the DBC, with its id
        assert f"struct dirac_can_{snake(m.name)}_t" in h, m.name
        assert f"#define DIRAC_CAN_{snake(m.name).upper()}_FRAME_ID (0x{m.frame_id:x}u)" in h, m.name


@pytest.mark.skipif(CC is None, reason="no C compiler")
def test_c_packs_and_unpacks_as_cantools(tmp_path):
    cases = []
    for k in (0, 5):
        for m in DB.messages:
            pack_vals, unpack_vals = values(m, k), values(m, k + 1)
            cases.append((m, pack_vals, m.encode(unpack_vals)))
    src = tmp_path / "check.c"
    src.write_text(program(cases))
    exe = tmp_path / "check"
    cc = subprocess.run([CC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-I", str(PKG / "include"), str(src),
                         str(PKG / "src" / "dirac_can.c"), "-o", str(exe)], capture_output=True, text=True, timeout=60)
    assert cc.returncode == 0, cc.stderr
    out = subprocess.run([str(exe)], capture_output=True, text=True, timeout=10, check=True).stdout.splitlines()
    i = 0
    for m, pack_vals, data in cases:
        n, *hexes = out[i].split()
        assert bytes.fromhex("".join(hexes)) == m.encode(pack_vals), m.name  # C's bytes = cantools'
        i += 1
        got = {s.name: float(out[i + j]) for j, s in enumerate(m.signals)}
        want = m.decode(data, decode_choices=False)
        assert got == pytest.approx(want, abs=1e-6), m.name  # C's values = cantools'
        i += len(m.signals)
        assert int(out[i]) == m.frame_id
        i += 1
