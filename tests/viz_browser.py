"""Headless Chromium for the viewer's browser tests and the frame-time bench:
Debian's chromium driven by its chromium-driver through selenium (the driver
is given, so selenium downloads nothing), and ``dirac viz`` as a subprocess
on 127.0.0.1 with its output kept."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from pathlib import Path

CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--disable-dev-shm-usage", "--window-size=1280,900")


def missing() -> str | None:
    """Why the browser tests cannot run here (None: they can)."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium not installed (pip install -e '.[test]')"
    for exe, pkg in (("chromium", "chromium"), ("chromedriver", "chromium-driver")):
        if shutil.which(exe) is None:
            return f"{exe} not found: install Debian's {pkg} (make deps does, as root)"
    return None


@contextmanager
def chromium():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    os.environ.setdefault("SE_OFFLINE", "true")  # never let selenium fetch a driver
    profile = tempfile.mkdtemp(prefix="dirac-chromium-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = shutil.which("chromium")
    for f in CHROMIUM_FLAGS:
        opts.add_argument(f)
    opts.add_argument(f"--user-data-dir={profile}")
    driver = webdriver.Chrome(options=opts, service=Service(executable_path=shutil.which("chromedriver")))
    try:
        driver.set_script_timeout(30)
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


class VizServer:
    """``dirac viz ARGS --port 0`` in a subprocess: its URL and its stderr lines."""

    def __init__(self, *args: str) -> None:
        cmd = [sys.executable, "-m", "dirac.cli", "viz", *args, "--port", "0"]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.err: list[str] = []
        threading.Thread(target=self._drain, daemon=True).start()
        line = self.proc.stdout.readline()  # "dirac viz: serving http://127.0.0.1:PORT/"
        if "serving" not in line:
            self.stop()
            raise RuntimeError(f"dirac viz did not start: {line!r} {''.join(self.err)}")
        self.url = line.split()[-1]

    def _drain(self) -> None:
        for line in self.proc.stderr:
            self.err.append(line)

    def stderr(self) -> str:
        time.sleep(0.05)
        return "".join(self.err)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()

    def __enter__(self) -> "VizServer":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def wait_for(driver, js: str, timeout: float = 40.0, what: str = ""):
    """Poll ``return (js)`` in the page until truthy; its value."""
    end = time.monotonic() + timeout
    last = None
    while time.monotonic() < end:
        last = driver.execute_script(f"return ({js});")
        if last:
            return last
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what or js} (last {last!r})")


ROOT = Path(__file__).resolve().parent.parent
