"""Headless Chromium (Debian's ``chromium``) driven over the DevTools protocol, for the dashboard
tests: open a page on 127.0.0.1, evaluate JavaScript, collect the page's exceptions and console
errors, take a screenshot. :func:`chromium` installs the package when it is missing and the
test runs as root with apt (about 25 s), else says why not (the tests skip with that reason)."""

from __future__ import annotations

import base64
import contextlib
import itertools
import json
import os
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run",
         "--disable-dev-shm-usage", "--window-size=1600,1000", "--remote-debugging-port=0",
         "--remote-allow-origins=*"]
_why_not: str | None = None
_tried = False


def chromium() -> tuple[str | None, str]:
    """(path of chromium, "") or (None, why it cannot be had)."""
    global _why_not, _tried
    exe = shutil.which("chromium")
    if exe:
        return exe, ""
    if not _tried:
        _tried = True
        if os.geteuid() != 0 or shutil.which("apt-get") is None:
            _why_not = "chromium not installed (apt-get install -y chromium needs root and apt)"
        else:
            env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
            try:
                r = subprocess.run(["apt-get", "install", "-y", "-q", "chromium"], env=env,
                                   capture_output=True, text=True, timeout=600)
                if r.returncode != 0:
                    subprocess.run(["apt-get", "update", "-q"], env=env, capture_output=True,
                                   timeout=300)
                    r = subprocess.run(["apt-get", "install", "-y", "-q", "chromium"], env=env,
                                       capture_output=True, text=True, timeout=600)
                if r.returncode != 0:
                    _why_not = ("apt-get install chromium failed: "
                                + (r.stderr.strip().splitlines() or ["?"])[-1])
            except (OSError, subprocess.TimeoutExpired) as exc:
                _why_not = f"apt-get install chromium failed: {exc}"
    exe = shutil.which("chromium")
    return (exe, "") if exe else (None, _why_not or "chromium not found")


class Browser:
    """One headless Chromium with one page (``open``), over CDP (``websockets``)."""

    def __init__(self, exe: str) -> None:
        from websockets.sync.client import connect

        self._dir = tempfile.mkdtemp(prefix="vfs-chromium-")
        self._proc = subprocess.Popen([exe, *FLAGS, f"--user-data-dir={self._dir}",
                                       "about:blank"], stdout=subprocess.DEVNULL,
                                      stderr=subprocess.PIPE, text=True)
        url = None
        t_end = time.monotonic() + 60
        assert self._proc.stderr is not None
        while time.monotonic() < t_end:
            line = self._proc.stderr.readline()
            if not line and self._proc.poll() is not None:
                break
            m = re.search(r"DevTools listening on (ws://\S+)", line)
            if m:
                url = m.group(1)
                break
        if url is None:
            self.close()
            raise RuntimeError("chromium did not start its DevTools endpoint")
        self._stack = contextlib.ExitStack()
        self._ws = self._stack.enter_context(connect(url, max_size=None, open_timeout=10))
        self._ids = itertools.count(1)
        self.session: str | None = None
        self.exceptions: list[str] = []
        self.console_errors: list[str] = []

    def _call(self, method: str, params: dict[str, Any] | None = None,
              session: bool = True, timeout: float = 30.0) -> dict[str, Any]:
        i = next(self._ids)
        msg: dict[str, Any] = {"id": i, "method": method, "params": params or {}}
        if session and self.session:
            msg["sessionId"] = self.session
        self._ws.send(json.dumps(msg))
        t_end = time.monotonic() + timeout
        while True:
            r = json.loads(self._ws.recv(timeout=max(0.1, t_end - time.monotonic())))
            if r.get("id") == i:
                if "error" in r:
                    raise RuntimeError(f"{method}: {r['error']}")
                return r.get("result", {})
            self._note(r)

    def _note(self, ev: dict[str, Any]) -> None:
        method, p = ev.get("method"), ev.get("params", {})
        if method == "Runtime.exceptionThrown":
            d = p.get("exceptionDetails", {})
            self.exceptions.append(d.get("exception", {}).get("description") or d.get("text", ""))
        elif method == "Runtime.consoleAPICalled" and p.get("type") == "error":
            self.console_errors.append(" ".join(str(a.get("value", a.get("description", "")))
                                                for a in p.get("args", [])))
        elif method == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
            self.console_errors.append(p["entry"].get("text", ""))

    def pump(self, seconds: float) -> None:
        """Collect events for ``seconds`` (the page runs meanwhile)."""
        t_end = time.monotonic() + seconds
        while (rem := t_end - time.monotonic()) > 0:
            try:
                self._note(json.loads(self._ws.recv(timeout=rem)))
            except TimeoutError:
                break

    def open(self, url: str) -> None:
        target = self._call("Target.createTarget", {"url": "about:blank"}, session=False)
        self.session = self._call("Target.attachToTarget", {"targetId": target["targetId"],
                                                            "flatten": True},
                                  session=False)["sessionId"]
        for domain in ("Runtime.enable", "Log.enable", "Page.enable"):
            self._call(domain)
        self._call("Page.navigate", {"url": url})

    def evaluate(self, expression: str) -> Any:
        r = self._call("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                            "awaitPromise": True})
        if "exceptionDetails" in r:
            raise RuntimeError(f"evaluate {expression!r}: {r['exceptionDetails']}")
        return r["result"].get("value")

    def wait_for(self, expression: str, timeout: float = 30.0) -> Any:
        """Evaluate ``expression`` until it is truthy (or ``timeout`` s: the last value)."""
        t_end = time.monotonic() + timeout
        while True:
            try:
                v = self.evaluate(expression)
            except RuntimeError:  # the page is not there yet
                v = None
            if v or time.monotonic() > t_end:
                return v
            self.pump(0.25)

    def screenshot(self, path: Path) -> int:
        data = base64.b64decode(self._call("Page.captureScreenshot", {"format": "png"})["data"])
        path.write_bytes(data)
        return len(data)

    def close(self) -> None:
        try:
            if hasattr(self, "_stack"):
                self._stack.close()
        finally:
            self._proc.terminate()
            try:
                self._proc.wait(10)
            except subprocess.TimeoutExpired:
                self._proc.kill()
            shutil.rmtree(self._dir, ignore_errors=True)

    def __enter__(self) -> Browser:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


#: what a dashboard test reads from the DOM: points per plot, the page's own error list,
#: events listed, the status line
DOM_STATE = """(() => ({
  points: Array.from(document.querySelectorAll('canvas')).map(
      c => [c.getAttribute('aria-label'), Number(c.getAttribute('data-points'))]),
  errors: Number(document.getElementById('errors').getAttribute('data-count')),
  error_text: document.getElementById('errors').textContent,
  events: Number(document.getElementById('events').getAttribute('data-count')),
  status: document.getElementById('status').textContent,
  progress: document.getElementById('progress-text').textContent,
}))()"""
