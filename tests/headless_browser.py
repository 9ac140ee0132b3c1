"""Headless Chromium driven over the DevTools protocol (a websocket on
127.0.0.1), for the browser-view test: open a page, read its text, take
screenshots at chosen moments. The browser is this test's own process,
stopped by PID."""
from __future__ import annotations

import base64
import json
import os
import shutil
import socket
import subprocess
import tempfile
import time
import urllib.request

CHROMIUM = shutil.which('chromium') or shutil.which('chromium-browser')
# Software WebGL (SwiftShader): the machine has no GPU.
FLAGS = ['--headless', '--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--no-first-run',
         '--disable-extensions', '--disable-background-networking', '--disable-sync', '--mute-audio',
         '--remote-debugging-address=127.0.0.1']


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


class HeadlessChromium:
    def __init__(self, url: str, width: int = 1280, height: int = 800, timeout_s: float = 60.0):
        if CHROMIUM is None:
            raise RuntimeError('chromium is not installed (scripts/test.sh installs the Debian package)')
        from websockets.sync.client import connect
        self.port = free_port()
        self.profile = tempfile.mkdtemp(prefix='bottleflip_chromium_')
        self.log = open(os.path.join(self.profile, 'chromium.log'), 'w')
        self.proc = subprocess.Popen([CHROMIUM, *FLAGS, f'--remote-debugging-port={self.port}',
                                      f'--user-data-dir={self.profile}', f'--window-size={width},{height}', url],
                                     stdout=self.log, stderr=subprocess.STDOUT, start_new_session=True)
        end = time.monotonic() + timeout_s
        ws_url = None
        while ws_url is None:
            if self.proc.poll() is not None or time.monotonic() > end:
                self.close()
                raise RuntimeError(f'chromium did not offer its DevTools endpoint (rc {self.proc.poll()})')
            try:
                with urllib.request.urlopen(f'http://127.0.0.1:{self.port}/json/list', timeout=2) as r:
                    pages = [t for t in json.load(r) if t.get('type') == 'page']
                ws_url = pages[0]['webSocketDebuggerUrl'] if pages else None
            except OSError:
                pass
            time.sleep(0.2)
        self.ws = connect(ws_url, max_size=64 * 2 ** 20, open_timeout=timeout_s)
        self._id = 0
        # the page's viewport exactly width x height (the window size includes the browser's frame)
        self.call('Emulation.setDeviceMetricsOverride', width=width, height=height, deviceScaleFactor=1,
                  mobile=False)

    def call(self, method: str, timeout_s: float = 60.0, **params):
        self._id += 1
        self.ws.send(json.dumps({'id': self._id, 'method': method, 'params': params}))
        end = time.monotonic() + timeout_s
        while True:
            msg = json.loads(self.ws.recv(timeout=max(0.1, end - time.monotonic())))
            if msg.get('id') == self._id:
                if 'error' in msg:
                    raise RuntimeError(f'{method}: {msg["error"]}')
                return msg['result']

    def text(self) -> str:
        """The page's visible text (document.body.innerText)."""
        r = self.call('Runtime.evaluate', expression='document.body ? document.body.innerText : ""',
                      returnByValue=True)
        return r['result'].get('value', '')

    def wait_for_text(self, words, timeout_s: float) -> str:
        end = time.monotonic() + timeout_s
        while True:
            t = self.text()
            if all(w in t for w in words) or time.monotonic() > end:
                return t
            time.sleep(0.2)

    def screenshot(self, path: str) -> None:
        data = self.call('Page.captureScreenshot', format='png')['data']
        with open(path, 'wb') as f:
            f.write(base64.b64decode(data))

    def close(self) -> None:
        try:
            self.ws.close()
        except Exception:  # noqa: BLE001 - best effort
            pass
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()
        shutil.rmtree(self.profile, ignore_errors=True)
