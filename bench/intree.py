"""Run a bench script (or any Python script) on another checkout's code.

    .venv/bin/python bench/intree.py TREE SCRIPT [ARGS...]

``TREE`` is a checkout of this repository, typically a ``git worktree`` of
a fixed commit, so that a long sweep measures that commit while the main
checkout is edited. ``dirac``, ``hal`` and ``sim_backend`` then come from
``TREE``; everything else (``dirac_msgs``, numpy, ...) from the ``.venv``.

Why this is needed: the ``.venv``'s editable install (scikit-build-core's
redirecting finder, ``_editable_skbc_dirac.py``) sits on ``sys.meta_path``
ahead of ``sys.path``, so it maps those packages to the checkout it was
installed from whatever the current directory or ``PYTHONPATH`` says: run
from a worktree, a script silently runs the main checkout's code. This
drops that finder and puts ``TREE`` first, then checks where ``dirac``
came from. Worker processes forked after that (sweep_bench's pool, on
Linux) inherit the import state; a spawned interpreter would not.
"""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

PACKAGES = ("dirac", "hal", "sim_backend")


def editable_finder(finder: object) -> bool:
    """Is this ``sys.meta_path`` entry scikit-build-core's editable redirect?"""
    return type(finder).__module__.startswith("_editable_skbc_")


def use_tree(tree: Path) -> None:
    """Import ``PACKAGES`` from ``tree`` from now on (none may be imported yet)."""
    if not (tree / "dirac" / "__init__.py").is_file():
        raise SystemExit(f"intree: {tree} is not a DiRAC checkout (no dirac/__init__.py)")
    loaded = [p for p in PACKAGES if p in sys.modules]
    if loaded:
        raise SystemExit(f"intree: {', '.join(loaded)} already imported")
    sys.meta_path[:] = [f for f in sys.meta_path if not editable_finder(f)]
    sys.path.insert(0, str(tree))
    import dirac

    where = Path(dirac.__file__).resolve()
    if not where.is_relative_to(tree.resolve()):
        raise SystemExit(f"intree: dirac still imports from {where}, not {tree}")


def main(argv: list[str]) -> None:
    if len(argv) < 2:
        raise SystemExit(__doc__.strip().splitlines()[2].strip())
    tree, script = Path(argv[0]), Path(argv[1])
    use_tree(tree)
    sys.argv = [str(script), *argv[2:]]
    sys.path.insert(1, str(script.resolve().parent))  # the script's own directory, as python SCRIPT has it
    runpy.run_path(str(script), run_name="__main__")


if __name__ == "__main__":
    main(sys.argv[1:])
