"""Render benchmark of the student live view (web/student.html) in headless Chromium.

Run on purpose, never in CI (its figures depend on the machine and its load):

    .venv/bin/python tests/benchmarks/render_bench.py [--particles 3000,10000,30000]
        [--seconds 10] [--size 1280x720] [--tiny 160x90]

For each particle count the stand-in hub (tests/web/dev_fixture.py --bench-particles N)
streams a scene whose N filling particles all move in every frame, at 60 frames/s, over
the real WebSocket and wire format. The real page decodes each frame, applies it to its
ParticleStore and draws on demand. Instrumentation goes in from outside through the page's
own probe (window.__fillsim: view, live, stream, store); nothing in web/ is changed.

Phases per particle count (PHASES below), each on a fresh page and session:
- on_demand: the page as a user runs it, rAF at Chromium's default (vsync, 60 Hz):
  frames drawn per second and the interval between draws; on_demand_tiny: the same on a
  tiny canvas, where rasterisation costs next to nothing;
- vsync_empty: an empty scene drawn on every rAF at the default settings: whether rAF
  itself runs at 60 Hz in headless Chromium;
- continuous: every rAF uploads the particles again and draws (a view callback bumps the
  store's version), in a Chromium with vsync and the frame-rate limit off
  (--disable-gpu-vsync --disable-frame-rate-limit): the view's maximum draw rate;
  continuous_tiny: its CPU-bound part (JS, command buffer, SwiftShader's vertex work);
  continuous_empty: a frame's fixed cost at full size (clear, composite, present);
  continuous_plain: flat points (three's PointsMaterial) instead of the paste impostors;
  continuous_no_msaa: the WebGL context without MSAA and without a preserved buffer.

CPU time of Chromium's processes (renderer = page JS, gpu-process = SwiftShader) and of
the fixture is read from /proc for each phase. A record goes to
tests/benchmarks/results/render/render-<UTC time>.json; a table is printed.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "web"))

from chromium import CHROMIUM, CHROMIUM_ARGS  # noqa: E402 - the web tests' own launch

from fillsim.ports import free_port  # noqa: E402

OUT = ROOT / "tests" / "benchmarks" / "results" / "render"
BASE_ARGS = CHROMIUM_ARGS  # as the web tests: software WebGL by SwiftShader
UNCAPPED_ARGS = ["--disable-gpu-vsync", "--disable-frame-rate-limit"]
CLK_TCK = os.sysconf("SC_CLK_TCK")

# Wraps the page's render, particle sync and message handler to time them, and adds a
# view callback that counts rAFs and, in continuous mode, marks the particles changed.
# A draw also notes the age of the newest frame it shows: the fixture's sim_time is the
# wall-clock time since the session started (same machine, same clock).
INSTRUMENT_JS = """async (startedAt) => {
  const p = window.__fillsim;
  const B = window.__bench = { continuous: false, rafs: 0, draws: [], renderMs: [], ageMs: [],
                               syncMs: [], msgMs: [], t0: performance.now(), frames0: 0 };
  const r = p.view.renderer, render = r.render.bind(r);
  r.render = (scene, camera) => {
    const t0 = performance.now();
    render(scene, camera);
    B.draws.push(t0); B.renderMs.push(performance.now() - t0);
    if (p.lastFrame) B.ageMs.push(Date.now() - 1000 * (startedAt + p.lastFrame.sim_time));
  };
  const sync = p.live.syncParticles.bind(p.live);
  p.live.syncParticles = () => {
    const t0 = performance.now(), changed = sync();
    if (changed) B.syncMs.push(performance.now() - t0);
    return changed;
  };
  const message = p.stream._message.bind(p.stream);
  p.stream._message = (data) => {
    const t0 = performance.now();
    message(data);
    B.msgMs.push(performance.now() - t0);
  };
  p.view.onBeforeRender(() => {
    B.rafs++;
    if (B.continuous) p.store.version++;
    return B.continuous;
  });
}"""

START_JS = """(continuous) => {
  const B = window.__bench;
  Object.assign(B, { continuous, rafs: 0, draws: [], renderMs: [], ageMs: [], syncMs: [], msgMs: [],
                     t0: performance.now(), frames0: window.__fillsim.stream.framesReceived });
}"""

STOP_JS = """() => {
  const B = window.__bench, p = window.__fillsim;
  const out = { seconds: (performance.now() - B.t0) / 1000, rafs: B.rafs, draws: B.draws,
                renderMs: B.renderMs, ageMs: B.ageMs, syncMs: B.syncMs, msgMs: B.msgMs,
                frames: p.stream.framesReceived - B.frames0, present: p.store.summary().present,
                canvas: [p.view.renderer.domElement.width, p.view.renderer.domElement.height] };
  B.continuous = false;
  return out;
}"""


def _api_js(method: str, tail: str, then: str) -> str:
    """A page function calling the fixture's API for the page's session with its token."""
    return f"""async () => {{
  const auth = JSON.parse(sessionStorage.getItem("fillsim.auth"));
  const sid = window.__fillsim.sessionId;
  const res = await fetch(`/api/sessions/${{sid}}{tail}`, {{ method: "{method}",
    headers: {{ Authorization: `Bearer ${{auth.token}}` }} }});
  {then}
}}"""


STARTED_AT_JS = _api_js("GET", "", "return (await res.json()).attempt.started_at;")
# End the page's session, so that the next page starts a new one (not re-attaches).
END_JS = _api_js("POST", "/end", "")

RENDERER_JS = """() => {
  const gl = window.__fillsim.view.renderer.getContext();
  const ext = gl.getExtension("WEBGL_debug_renderer_info");
  return { renderer: gl.getParameter(ext ? ext.UNMASKED_RENDERER_WEBGL : gl.RENDERER),
           vendor: gl.getParameter(ext ? ext.UNMASKED_VENDOR_WEBGL : gl.VENDOR),
           version: gl.getParameter(gl.VERSION) };
}"""


def git_commit() -> str:
    r = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True)
    return r.stdout.decode().strip() or "unknown"


def cpu_model() -> str:
    text = Path("/proc/cpuinfo").read_text()
    m = re.search(r"^model name\s*:\s*(.+)$", text, re.M)
    return m.group(1).strip() if m else "unknown"


def _stat(pid: int) -> tuple[int, float] | None:
    """(parent pid, CPU seconds) of a process, or None once it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return int(fields[1]), (int(fields[11]) + int(fields[12])) / CLK_TCK


def _kind(pid: int) -> str:
    """Chromium's process type from its command line (browser when it has none)."""
    try:
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
    except OSError:
        return "gone"
    m = re.search(r"--type=([a-z-]+)", cmd)
    if "chrom" not in cmd:
        return "playwright"  # its node driver, our only other child
    return m.group(1) if m else "browser"


def own_cpu(server_pid: int) -> dict[str, float]:
    """CPU seconds so far of this script's Chromium processes (by type) and of the fixture."""
    stats = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and (st := _stat(int(d.name))):
            stats[int(d.name)] = st
    me = os.getpid()
    out = {"fixture": 0.0, "bench": stats.get(me, (0, 0.0))[1]}
    for pid, (_, cpu) in stats.items():
        p = pid
        while p in stats and p not in (me, 1, 0):
            p = stats[p][0]
        if pid == server_pid:
            out["fixture"] += cpu
        elif p == me and pid != me:
            kind = _kind(pid)
            out[kind] = out.get(kind, 0.0) + cpu
    return out


def cpu_ticks() -> tuple[int, int, int]:
    """(all, busy, stolen) jiffies of the machine: busy less our own processes is what
    others used meanwhile; a VM's steal shows the host taking cores."""
    f = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    return sum(f[:8]), f[0] + f[1] + f[2] + f[5] + f[6], f[7]


def busiest_others(seconds: float = 1.0, top: int = 5) -> list[dict]:
    """The processes (other than this one) using the most CPU over a short sample."""

    def sample() -> dict[int, float]:
        out = {}
        for d in Path("/proc").iterdir():
            if d.name.isdigit() and (st := _stat(int(d.name))):
                out[int(d.name)] = st[1]
        return out

    a = sample()
    time.sleep(seconds)
    b = sample()
    rows = []
    for pid, cpu in b.items():
        share = (cpu - a.get(pid, cpu)) / seconds
        if pid != os.getpid() and share > 0.05:
            try:
                name = Path(f"/proc/{pid}/comm").read_text().strip()
            except OSError:
                continue
            rows.append({"pid": pid, "comm": name, "cores": round(share, 2)})
    return sorted(rows, key=lambda r: -r["cores"])[:top]


def start_fixture(n: int) -> tuple[subprocess.Popen, str]:
    port = free_port()
    cmd = [sys.executable, str(ROOT / "tests/web/dev_fixture.py"), "--port", str(port)]
    proc = subprocess.Popen([*cmd, "--bench-particles", str(n)], cwd=ROOT)
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"{base}/api/openapi.json", timeout=2).status_code == 200:
                return proc, base
        except httpx.HTTPError:
            pass
        if proc.poll() is not None:
            break
        time.sleep(0.2)
    proc.kill()
    raise RuntimeError("the dev fixture did not start")


def open_live_view(browser, base: str, n: int, size: tuple[int, int], init: str | None = None):
    """Log in as the fixture's student, start a session and wait for all n particles."""
    page = browser.new_page(viewport={"width": size[0] + 400, "height": size[1] + 120})
    if init:
        page.add_init_script(init)
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.errors = errors
    page.goto(f"{base}/index.html")
    page.fill("#username", "student1")
    page.fill("#password", "student-pass")
    page.click("#login-button")
    page.wait_for_url("**/student.html*")
    page.wait_for_selector("#picker:not([hidden])", timeout=30_000)
    page.click("#start-form button")
    page.wait_for_function(
        "(n) => window.__fillsim && window.__fillsim.view && window.__fillsim.store.nSlots === n",
        arg=n,
        timeout=60_000,
    )
    set_canvas(page, size)
    started_at = page.evaluate(STARTED_AT_JS)
    page.evaluate(INSTRUMENT_JS, started_at)
    return page


def set_canvas(page, size: tuple[int, int]) -> None:
    """Give the view an exact CSS size (the HUD keeps the rest) and wait for the resize."""
    w, h = size
    page.evaluate(
        """([w, h]) => Object.assign(document.querySelector("#view").style,
             { flex: "none", width: `${w}px`, height: `${h}px` })""",
        [w, h],
    )
    page.wait_for_function(
        """([w, h]) => { const c = window.__fillsim.view.renderer.domElement;
                         return c.width === w && c.height === h; }""",
        arg=[w, h],
        timeout=10_000,
    )


def measure(page, server_pid: int, seconds: float, continuous: bool) -> dict:
    page.evaluate(START_JS, continuous)
    page.wait_for_timeout(1000)  # settle into the mode before timing it
    page.evaluate(START_JS, continuous)
    cpu0, load0, ticks0, t0 = own_cpu(server_pid), os.getloadavg()[0], cpu_ticks(), time.time()
    page.wait_for_timeout(seconds * 1000)
    cpu1, ticks1, wall = own_cpu(server_pid), cpu_ticks(), time.time() - t0
    raw = page.evaluate(STOP_JS)
    secs = raw["seconds"]
    draws = len(raw["draws"])
    gaps = np.diff(raw["draws"]) if draws > 2 else np.array([np.nan])
    cores = {k: round((cpu1.get(k, 0.0) - v) / wall, 3) for k, v in cpu0.items()}
    busy = (ticks1[1] - ticks0[1]) / CLK_TCK / wall

    def pct(xs: list[float], q: float) -> float:
        return round(float(np.percentile(xs, q)), 1) if xs else float("nan")

    def mean(xs: list[float]) -> float:
        return round(float(np.mean(xs)), 3) if xs else float("nan")

    return {
        "seconds": round(secs, 2),
        "canvas": raw["canvas"],
        "particles_present": raw["present"],
        "frames_received_per_s": round(raw["frames"] / secs, 1),
        "drawn_per_s": round(draws / secs, 1),
        "raf_per_s": round(raw["rafs"] / secs, 1),
        "frame_ms_p50": round(float(np.percentile(gaps, 50)), 2),
        "frame_ms_p99": round(float(np.percentile(gaps, 99)), 2),
        "frame_ms_max": round(float(np.max(gaps)), 2),
        # age of the newest frame a draw shows: socket backlog + wait for rAF + draw call
        "age_ms_p50": pct(raw["ageMs"], 50),
        "age_ms_p99": pct(raw["ageMs"], 99),
        # JS on the page's main thread (a laptop pays this on its CPU too)
        "js_ms_decode_apply_per_message": mean(raw["msgMs"]),
        "js_ms_sync_per_upload": mean(raw["syncMs"]),
        "js_ms_render_call_per_draw": mean(raw["renderMs"]),
        "cpu_cores_used": cores,  # CPU seconds per second, per Chromium process type
        "other_processes_cores": round(max(busy - sum(cores.values()), 0.0), 3),
        "steal_fraction": round((ticks1[2] - ticks0[2]) / max(ticks1[0] - ticks0[0], 1), 3),
        "load_1min_at_start": round(load0, 2),
    }


# (name, uncapped rAF, tiny canvas, continuous, variant): each phase on a fresh page and
# session, so that no backlog of frames from a slower phase is drained into the next.
PHASES = (
    ("on_demand", False, False, False, None),  # as a user runs it
    ("on_demand_tiny", False, True, False, None),  # the same without rasterisation
    ("vsync_empty", False, False, True, "empty"),  # does rAF run at 60 Hz here?
    ("continuous", True, False, True, None),  # the maximum draw rate
    ("continuous_tiny", True, True, True, None),  # its CPU-bound part
    ("continuous_empty", True, False, True, "empty"),  # a frame's fixed cost at full size
    ("continuous_plain", True, False, True, "plain"),  # flat points instead of impostors
    ("continuous_no_msaa", True, False, True, "no_msaa"),  # no MSAA, no preserved buffer
)

# Variants, applied from outside the page. plain: three's PointsMaterial with the same
# footprint in pixels (no discard, no gl_FragDepth); empty: nothing but the background.
VARIANT_JS = {
    "plain": """async () => {
      const THREE = await import("three");
      const live = window.__fillsim.live;
      const flat = (r, color) => new THREE.PointsMaterial({ color, sizeAttenuation: true,
        size: (2 * r) / Math.tan(THREE.MathUtils.degToRad(live.camera.fov) / 2) });
      live.filling.material = flat(live.particleRadius, "#e8c27a");
      if (live.wall) live.wall.material = flat(live.particleRadius * 0.8, "#b9b1a3");
      live.materials = () => [];  // no impostor uniforms to keep up
    }""",
    "empty": """() => {
      for (const o of window.__fillsim.live.scene.children) o.visible = false;
    }""",
}
# Before the page's scripts: every WebGL context without MSAA or a preserved buffer (the
# view asks for both; this shows what they cost).
NO_MSAA_INIT = """(() => {
  const get = HTMLCanvasElement.prototype.getContext;
  HTMLCanvasElement.prototype.getContext = function (type, attrs) {
    if (type === "webgl2") attrs = { ...attrs, antialias: false, preserveDrawingBuffer: false };
    return get.call(this, type, attrs);
  };
})()"""


def run(particles: list[int], seconds: float, size: tuple[int, int], tiny: tuple[int, int]):
    from playwright.sync_api import sync_playwright

    results: dict[int, dict] = {n: {"particles": n, "page_errors": []} for n in particles}
    info: dict = {"chromium_args": {}}
    with sync_playwright() as pw:
        for uncapped in (False, True):
            args = BASE_ARGS + (UNCAPPED_ARGS if uncapped else [])
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=args)
            info["browser_version"] = browser.version
            info["chromium_args"]["uncapped" if uncapped else "default"] = args
            for n in particles:
                proc, base = start_fixture(n)
                try:
                    for name, unc, small, continuous, variant in PHASES:
                        if unc != uncapped:
                            continue
                        init = NO_MSAA_INIT if variant == "no_msaa" else None
                        page = open_live_view(browser, base, n, tiny if small else size, init)
                        info.setdefault("webgl", page.evaluate(RENDERER_JS))
                        if variant in VARIANT_JS:
                            page.evaluate(VARIANT_JS[variant])
                        results[n][name] = measure(page, proc.pid, seconds, continuous)
                        results[n]["page_errors"].extend(page.errors)
                        page.evaluate(END_JS)
                        page.close()
                        print(f"  {n} particles, {name}: {results[n][name]['drawn_per_s']}/s")
                finally:
                    proc.terminate()
                    proc.wait(10)
            browser.close()
    return info, [results[n] for n in particles]


def print_table(record: dict) -> None:
    m = record["machine"]
    print(f"\n{record['webgl']['renderer']}; Chromium {record['browser_version']}")
    print(
        f"{m['cpu']}, {m['cores']} cores, load {m['load_average_start']} -> {m['load_average_end']}"
    )
    print(f"canvas {record['canvas']} (tiny {record['tiny_canvas']}), stream 60 frames/s\n")
    head = (
        f"{'particles':>9} {'phase':<19} {'drawn/s':>7} {'recv/s':>6} {'p50 ms':>7} {'p99 ms':>7}"
        f" {'age p50':>7} {'decode':>6} {'render':>6} {'page':>5} {'gpu':>5} {'others':>6}"
    )
    print(head + "\n" + " " * 56 + "(JS ms per call) (CPU cores)")
    print("-" * len(head))
    for case in record["cases"]:
        for name, *_ in PHASES:
            r = case[name]
            cores = r["cpu_cores_used"]
            print(
                f"{case['particles']:>9} {name:<19} {r['drawn_per_s']:>7.1f}"
                f" {r['frames_received_per_s']:>6.1f} {r['frame_ms_p50']:>7.1f}"
                f" {r['frame_ms_p99']:>7.1f} {r['age_ms_p50']:>7.0f}"
                f" {r['js_ms_decode_apply_per_message']:>6.2f}"
                f" {r['js_ms_render_call_per_draw']:>6.2f} {cores.get('renderer', 0):>5.2f}"
                f" {cores.get('gpu-process', 0):>5.2f} {r['other_processes_cores']:>6.2f}"
            )


def parse_size(text: str) -> tuple[int, int]:
    w, h = text.lower().split("x")
    return int(w), int(h)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", default="3000,10000,30000")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--size", type=parse_size, default=(1280, 720), help="canvas, WxH px")
    ap.add_argument("--tiny", type=parse_size, default=(160, 90), help="tiny canvas, WxH px")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    particles = [int(x) for x in args.particles.split(",")]

    started = datetime.now(UTC)
    load_start = os.getloadavg()
    others = busiest_others()
    print(f"load average {load_start}; busiest other processes: {others}")
    info, cases = run(particles, args.seconds, args.size, args.tiny)
    record = {
        "benchmark": "render",
        "date": started.isoformat(timespec="seconds"),
        "commit": git_commit(),
        "machine": {
            "cpu": cpu_model(),
            "cores": os.cpu_count(),
            "load_average_start": [round(x, 2) for x in load_start],
            "load_average_end": [round(x, 2) for x in os.getloadavg()],
            "busiest_other_processes_at_start": others,
        },
        **info,
        "canvas": "x".join(map(str, args.size)),
        "tiny_canvas": "x".join(map(str, args.tiny)),
        "device_pixel_ratio": 1,
        "stream_hz": 60,
        "seconds_per_phase": args.seconds,
        "cases": cases,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"render-{started.strftime('%Y%m%dT%H%M%SZ')}.json"
    path.write_text(json.dumps(record, indent=2) + "\n")
    print_table(record)
    print(f"\nrecord: {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}")


if __name__ == "__main__":
    main()
