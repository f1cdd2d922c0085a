"""A headless Chromium driven over the DevTools protocol (no extra dependency: `websockets` comes with
viser): open a page, collect its console, read the DOM, take a screenshot."""

from __future__ import annotations

import asyncio
import base64
import json
import os
import shutil
import subprocess
import time
import urllib.request
from pathlib import Path

CANDIDATES = ("chromium", "chromium-browser", "google-chrome")


def find_chromium(install: bool = True) -> str | None:
    """The browser, installed from the system's package manager when missing (root with apt-get)."""
    for name in CANDIDATES:
        if shutil.which(name):
            return shutil.which(name)
    if install and shutil.which("apt-get") and os.geteuid() == 0:
        subprocess.run(["apt-get", "install", "-y", "--no-install-recommends", "chromium"], capture_output=True, timeout=600)
        return shutil.which("chromium")
    return None


def visit(browser: str, url: str, seconds: float, screenshot: Path, port: int = 9339) -> dict:
    """Load `url`, wait `seconds`, screenshot it; gives the console lines and the page's canvas count and text."""
    proc = subprocess.Popen([browser, "--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                             f"--remote-debugging-port={port}", "--window-size=1280,800", "about:blank"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        for _ in range(100):
            try:
                tabs = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json"))
                break
            except OSError:
                time.sleep(0.2)
        page = next(t for t in tabs if t["type"] == "page")["webSocketDebuggerUrl"]
        return asyncio.run(_drive(page, url, seconds, screenshot))
    finally:
        proc.terminate()
        proc.wait(timeout=30)


async def _drive(page: str, url: str, seconds: float, screenshot: Path) -> dict:
    import websockets

    console: list[str] = []
    async with websockets.connect(page, max_size=2**28) as ws:
        ids = iter(range(1, 10**6))

        async def call(method: str, params: dict | None = None) -> dict:
            i = next(ids)
            await ws.send(json.dumps({"id": i, "method": method, "params": params or {}}))
            while True:
                msg = json.loads(await ws.recv())
                if msg.get("id") == i:
                    return msg.get("result", {})
                _note(msg, console)

        for domain in ("Runtime", "Log", "Page"):
            await call(f"{domain}.enable")
        await call("Page.navigate", {"url": url})
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                _note(json.loads(await asyncio.wait_for(ws.recv(), 0.5)), console)
            except asyncio.TimeoutError:
                pass
        probe = await call("Runtime.evaluate", {"expression": "JSON.stringify({canvases: document.querySelectorAll('canvas').length, "
                                                               "text: document.body.innerText})", "returnByValue": True})
        shot = await call("Page.captureScreenshot", {"format": "png"})
    screenshot.write_bytes(base64.b64decode(shot["data"]))
    return {"console": console, **json.loads(probe["result"]["value"])}


def _note(msg: dict, console: list[str]) -> None:
    method, params = msg.get("method"), msg.get("params", {})
    if method == "Runtime.consoleAPICalled":
        console.append(" ".join(str(a.get("value", a.get("description", ""))) for a in params.get("args", [])))
    elif method == "Log.entryAdded":
        console.append(params["entry"]["text"])
    elif method == "Runtime.exceptionThrown":
        console.append("exception: " + params["exceptionDetails"].get("text", ""))
