"""Start lcm-spy with DiRAC's message classes (dirac_types.jar) on the
classpath, so that it decodes every DiRAC channel field by field.

On these machines multicast stays inside a private network namespace: run it
there (``ip netns exec NS dirac spy``), or point it at a log being replayed
(``lcm-logplayer --lcm-url=URL run.log`` with the same URL). ``--check``
prints what would run and checks the jar holds every message type, without
opening a window."""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import zipfile
from pathlib import Path

from ..transport import DEFAULT_URL

HELP = "lcm-spy with DiRAC's types (decodes live traffic)"


class SpyError(OSError):
    """Java, lcm-spy or the jar of the types is missing."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--lcm-url", default=os.environ.get("LCM_DEFAULT_URL", DEFAULT_URL),
                   help=f"LCM URL to listen on (default $LCM_DEFAULT_URL or {DEFAULT_URL})")
    p.add_argument("--check", action="store_true", help="print the command and check the jar; do not start")


def lcm_prefix() -> Path:
    """site-packages of the lcm wheel: bin/lcm-spy, share/java/lcm.jar."""
    import lcm

    return Path(lcm.__file__).resolve().parents[1]


def types_jar() -> Path:
    """The jar CMake built beside dirac_msgs ($DIRAC_TYPES_JAR overrides it)."""
    if os.environ.get("DIRAC_TYPES_JAR"):
        return Path(os.environ["DIRAC_TYPES_JAR"])
    import dirac_msgs

    return Path(dirac_msgs.__file__).resolve().parent / "java" / "dirac_types.jar"


def lcm_jar() -> Path:
    return lcm_prefix() / "share" / "java" / "lcm.jar"


def missing_types(jar: Path) -> list[str]:
    """LCM types of dirac_msgs with no class in ``jar`` (a stale or partial build)."""
    import dirac_msgs

    names = {n for n in dir(dirac_msgs) if n.endswith("_t")}
    with zipfile.ZipFile(jar) as z:
        have = {Path(n).stem for n in z.namelist() if n.startswith("dirac_msgs/") and n.endswith(".class")}
    return sorted(names - have)


def spy_command(lcm_url: str) -> tuple[list[str], dict[str, str]]:
    """The command and environment that start lcm-spy; SpyError with the remedy if something is missing."""
    if shutil.which("java") is None:
        raise SpyError("java not found: lcm-spy needs a JRE (`make deps` installs default-jdk-headless)")
    jar = types_jar()
    if not jar.is_file():
        raise SpyError(f"{jar} not found: it is built with the package when a JDK is present "
                       "(install one, e.g. `make deps`, then reinstall: `make venv`)")
    lacking = missing_types(jar)
    if lacking:
        raise SpyError(f"{jar} has no class for {', '.join(lacking)}: stale; reinstall (`make venv`)")
    spy = lcm_prefix() / "bin" / "lcm-spy"  # the real script (the venv's bin/ one is a wrapper)
    if not spy.is_file() or not lcm_jar().is_file():
        raise SpyError(f"lcm-spy or lcm.jar missing under {lcm_prefix()}: reinstall the lcm wheel")
    env = dict(os.environ)
    env["CLASSPATH"] = os.pathsep.join(p for p in (str(jar), env.get("CLASSPATH", "")) if p)
    return [str(spy), f"--lcm-url={lcm_url}"], env


def run(args: argparse.Namespace) -> int:
    cmd, env = spy_command(args.lcm_url)
    if args.check:
        print(f"CLASSPATH={env['CLASSPATH']}")
        print(" ".join(cmd))
        return 0
    proc = subprocess.Popen(cmd, env=env)
    try:
        return proc.wait()
    except KeyboardInterrupt:
        proc.terminate()  # lcm-spy execs java: this is the JVM itself
        proc.wait(timeout=5)
        raise
