"""bench/intree.py: a script run on another checkout's packages, past the
.venv's editable finder (which PYTHONPATH does not beat)."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
INTREE = ROOT / "bench" / "intree.py"


def run(*args: str, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=60, env=env)


def fake_tree(tmp_path: Path) -> Path:
    tree = tmp_path / "tree"
    for pkg in ("dirac", "sim_backend"):
        (tree / pkg).mkdir(parents=True)
        (tree / pkg / "__init__.py").write_text("WHO = 'the tree'\n")
    return tree


def test_the_script_imports_the_tree_s_packages_and_gets_its_arguments(tmp_path):
    tree = fake_tree(tmp_path)
    script = tmp_path / "show.py"
    script.write_text("import sys, dirac, sim_backend\nprint(dirac.WHO, sim_backend.WHO, sys.argv[1:])\n")
    p = run(str(INTREE), str(tree), str(script), "--seeds", "3")
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "the tree the tree ['--seeds', '3']"


def test_a_directory_that_is_no_checkout_is_refused(tmp_path):
    p = run(str(INTREE), str(tmp_path), str(INTREE))
    assert p.returncode != 0 and "is not a DiRAC checkout" in p.stderr
