"""deploy/proxy/ nginx config: `nginx -t`, and a real nginx in front of a small backend:
HTTP redirects to HTTPS, HSTS is sent, the frames WebSocket is upgraded end to end."""

from __future__ import annotations

import asyncio
import shutil
import ssl
import subprocess
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from deploy_helpers import DEPLOY

from fillsim.ports import free_port

NGINX = shutil.which("nginx") or ("/usr/sbin/nginx" if Path("/usr/sbin/nginx").exists() else None)
pytestmark = pytest.mark.skipif(
    NGINX is None, reason="nginx is not installed here (apt-get install nginx-light)")


def site(tmp: Path, certs: Path, upstream_port: int, http: int, https: int) -> Path:
    conf = (DEPLOY / "proxy" / "fillsim.conf").read_text()
    conf = conf.replace("/etc/fillsim/tls/https", str(certs / "https"))
    conf = conf.replace("/var/log/nginx", str(tmp))
    conf = conf.replace("listen 80;", f"listen 127.0.0.1:{http};")
    conf = conf.replace("listen 443 ssl;", f"listen 127.0.0.1:{https} ssl;")
    conf = conf.replace("listen [::]:80;", "").replace("listen [::]:443 ssl;", "")
    upstream = (DEPLOY / "proxy" / "upstream-host.conf").read_text().replace(
        "127.0.0.1:8000", f"127.0.0.1:{upstream_port}")
    (tmp / "fillsim.conf").write_text(conf)
    (tmp / "upstream.conf").write_text(upstream)
    main = tmp / "nginx.conf"
    main.write_text(f"""
pid {tmp}/nginx.pid;
error_log {tmp}/error.log;
daemon off;
events {{}}
http {{
    client_body_temp_path {tmp}/body;
    proxy_temp_path {tmp}/proxy;
    fastcgi_temp_path {tmp}/fcgi;
    uwsgi_temp_path {tmp}/uwsgi;
    scgi_temp_path {tmp}/scgi;
    include {tmp}/upstream.conf;
    include {tmp}/fillsim.conf;
}}
""")
    return main


def test_nginx_accepts_the_config(tmp_path, certs):
    main = site(tmp_path, certs, 8000, free_port(), free_port())
    out = subprocess.run([NGINX, "-t", "-c", str(main)], capture_output=True, text=True,
                         timeout=30)
    assert out.returncode == 0, out.stderr


class Backend:
    """A stand-in hub: /api/health over HTTP and an echo WebSocket on the frames path."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.paths: list[str] = []
        self.loop = asyncio.new_event_loop()
        self.ready = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        assert self.ready.wait(10)

    def _run(self) -> None:
        from websockets.asyncio.server import serve
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        async def handler(ws):
            self.paths.append(ws.request.path)
            async for msg in ws:
                await ws.send(msg)

        def plain_http(conn, request):
            if request.headers.get("Upgrade", "").lower() != "websocket":
                self.paths.append(request.path)
                body = b'{"status":"ok"}'
                return Response(200, "OK", Headers({"Content-Type": "application/json",
                                                    "Content-Length": str(len(body))}), body)
            return None

        async def main():
            self.stopped = asyncio.Event()
            async with serve(handler, "127.0.0.1", self.port, process_request=plain_http):
                self.ready.set()
                await self.stopped.wait()

        asyncio.set_event_loop(self.loop)
        self.loop.run_until_complete(main())
        self.loop.close()

    def stop(self) -> None:
        self.loop.call_soon_threadsafe(self.stopped.set)
        self.thread.join(timeout=10)


@pytest.fixture
def proxy(tmp_path, certs):
    pytest.importorskip("websockets")
    backend = Backend(free_port())
    http, https = free_port(), free_port()
    main = site(tmp_path, certs, backend.port, http, https)
    proc = subprocess.Popen([NGINX, "-c", str(main)], stderr=subprocess.PIPE, text=True)
    ctx = ssl.create_default_context(cafile=str(certs / "ca.crt"))
    deadline = time.monotonic() + 10
    while True:
        try:
            urllib.request.urlopen(f"https://localhost:{https}/api/health", context=ctx,
                                   timeout=2)
            break
        except (urllib.error.URLError, ConnectionError):
            if time.monotonic() > deadline or proc.poll() is not None:
                proc.kill()
                log = (tmp_path / 'error.log').read_text()
                raise AssertionError(f"nginx did not come up: {log}") from None
            time.sleep(0.1)
    yield {"http": http, "https": https, "ctx": ctx, "backend": backend, "log": tmp_path}
    proc.terminate()
    proc.wait(timeout=10)
    backend.stop()


def test_https_sends_hsts_and_http_redirects(proxy):
    r = urllib.request.urlopen(f"https://localhost:{proxy['https']}/api/health",
                               context=proxy["ctx"], timeout=5)
    assert r.status == 200 and r.read() == b'{"status":"ok"}'
    hsts = r.headers["Strict-Transport-Security"]
    assert hsts and "max-age=" in hsts and int(hsts.split("max-age=")[1].split(";")[0]) >= 31536000

    class NoRedirect(urllib.request.HTTPRedirectHandler):
        def redirect_request(self, *a, **k):
            return None

    opener = urllib.request.build_opener(NoRedirect)
    with pytest.raises(urllib.error.HTTPError) as err:
        opener.open(f"http://localhost:{proxy['http']}/student.html", timeout=5)
    assert err.value.code == 301
    assert err.value.headers["Location"] == "https://localhost/student.html"


def test_frames_websocket_is_upgraded_through_the_proxy(proxy):
    from websockets.sync.client import connect

    url = f"wss://localhost:{proxy['https']}/api/sessions/abc123/frames?token=secret-jwt"
    with connect(url, ssl=proxy["ctx"], open_timeout=5) as ws:
        ws.send(b"\x00\x01binary frame")
        assert ws.recv(timeout=5) == b"\x00\x01binary frame"
    assert "/api/sessions/abc123/frames?token=secret-jwt" in proxy["backend"].paths
    time.sleep(0.2)  # the access log line is written when the socket closes
    log = (proxy["log"] / "fillsim.access.log").read_text()
    assert "/api/sessions/abc123/frames" in log and "secret-jwt" not in log
