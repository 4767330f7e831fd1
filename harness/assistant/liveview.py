"""`harness capture --serve PORT`: a local web page of the capture assistant, updating live.

Served by the standard library on 127.0.0.1 only (never another interface): the latest frame
with its matches to the last keyframe drawn, the match-ratio trace against the threshold, the
kept frames and every warning. The page polls ``state.json`` twice a second; nothing is
uploaded and no file outside the capture's output folder is read.
"""

from __future__ import annotations

import json
import math
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import cv2
import numpy as np

PAGE = """<!doctype html>
<html><head><meta charset="utf-8"><title>harness capture</title>
<style>
body { font-family: sans-serif; margin: 16px; background: #fafafa; color: #222; }
#top { display: flex; gap: 16px; align-items: flex-start; }
#latest { max-width: 640px; border: 1px solid #999; }
#status { font-size: 15px; line-height: 1.6; }
#trace { border: 1px solid #999; background: #fff; }
#trace text { font-size: 11px; fill: #333; }
#keys img { height: 80px; margin: 2px; border: 1px solid #999; }
#review div { color: #a40000; font-weight: bold; margin-bottom: 4px; }
#warnings { color: #a40000; font-size: 13px; max-height: 160px; overflow-y: auto; }
.none { color: #2a7 !important; font-weight: normal !important; }
</style></head>
<body>
<h2>harness capture</h2>
<div id="top">
  <img id="latest" alt="latest frame">
  <div id="status">waiting for frames</div>
</div>
<h3>match ratio to the last keyframe</h3>
<svg id="trace" width="900" height="220" role="img" aria-label="match ratio per frame"></svg>
<h3>kept frames</h3><div id="keys"></div>
<h3>warnings</h3><div id="review"></div><div id="warnings"></div>
<script>
let shown = 0;
const W = 900, H = 220, L = 48, R = 12, T = 22, B = 40;
function el(tag, attrs, text) {
  const e = document.createElementNS('http://www.w3.org/2000/svg', tag);
  for (const k in attrs) e.setAttribute(k, attrs[k]);
  if (text !== undefined) e.textContent = text;
  return e;
}
function deg(s, f) { return s.degrees_per_frame ? ` (${(f * s.degrees_per_frame).toFixed(0)}°)` : ''; }
function drawTrace(s) {
  const svg = document.getElementById('trace');
  svg.replaceChildren();
  const n = Math.max(s.trace.length, 2), top = 1.2;
  const x = i => L + i / (n - 1) * (W - L - R), y = v => T + (1 - Math.min(v, top) / top) * (H - T - B);
  svg.appendChild(el('rect', {x: L, y: T, width: W - L - R, height: H - T - B, fill: 'none', stroke: '#999'}));
  for (let v = 0; v <= top + 1e-9; v += 0.2) {
    svg.appendChild(el('line', {x1: L - 4, x2: W - R, y1: y(v), y2: y(v), stroke: '#eee'}));
    svg.appendChild(el('text', {x: L - 8, y: y(v) + 4, 'text-anchor': 'end'}, v.toFixed(1)));
  }
  const step = Math.max(1, Math.ceil((n - 1) / 8));
  for (let i = 0; i < n; i += step) {
    svg.appendChild(el('line', {x1: x(i), x2: x(i), y1: H - B, y2: H - B + 4, stroke: '#333'}));
    svg.appendChild(el('text', {x: x(i), y: H - B + 16, 'text-anchor': 'middle'}, String(i) + deg(s, i)));
  }
  svg.appendChild(el('text', {x: (L + W - R) / 2, y: H - 4, 'text-anchor': 'middle'},
    s.degrees_per_frame ? 'frame (degrees turned)' : 'frame'));
  svg.appendChild(el('text', {x: 12, y: (T + H - B) / 2, transform: `rotate(-90 12 ${(T + H - B) / 2})`,
    'text-anchor': 'middle'}, 'match ratio'));
  s.kept.forEach((k, j) => {
    svg.appendChild(el('line', {x1: x(k.frame), x2: x(k.frame), y1: T, y2: H - B, stroke: '#2a7'}));
    svg.appendChild(el('text', {x: x(k.frame) + 2, y: T - 6, fill: '#2a7'}, 'k' + j));
  });
  svg.appendChild(el('line', {x1: L, x2: W - R, y1: y(s.threshold), y2: y(s.threshold), stroke: '#c00',
    'stroke-dasharray': '4'}));
  svg.appendChild(el('text', {x: W - R - 4, y: y(s.threshold) - 4, 'text-anchor': 'end', fill: '#c00'},
    'threshold ' + s.threshold.toFixed(2) + ': a photograph is taken at or below it'));
  const pts = s.trace.map((v, i) => v === null ? '' : `${x(i).toFixed(1)},${y(v).toFixed(1)}`).join(' ');
  svg.appendChild(el('polyline', {fill: 'none', stroke: '#225', 'stroke-width': 1.5, points: pts}));
  svg.appendChild(el('text', {x: L + 6, y: T + 14, fill: '#225'}, 'ratio of each frame (green: keyframes)'));
}
function line(label, value) {
  const d = document.createElement('div');
  d.append(label + ' ');
  const b = document.createElement('b'); b.textContent = value; d.append(b);
  return d;
}
async function tick() {
  const r = await fetch('state.json', {cache: 'no-store'});
  const s = await r.json();
  const st = document.getElementById('status');
  st.replaceChildren(line('frames seen', String(s.frames)), line('kept', String(s.kept.length)),
    line('ratio', (s.ratio === null ? '-' : s.ratio.toFixed(2)) + ' / threshold ' + s.threshold.toFixed(2)),
    line('degrees per frame', s.degrees_per_frame ? s.degrees_per_frame.toFixed(2) : 'unknown (--degrees-per-frame or --rpm)'),
    line('implied step between keyframes', s.implied_step_deg ? s.implied_step_deg.toFixed(1) + '°' : '-'),
    line("advisor's pick", s.advice_pick ? s.advice_pick + (s.advice_verdict ? ' (' + s.advice_verdict + ')' : '')
                                         : 'after the first two keyframes'),
    line('', s.stopped ? 'stopped: ' + s.stopped : 'capturing'));
  document.getElementById('latest').src = 'latest.jpg?f=' + s.frames;
  drawTrace(s);
  const keys = document.getElementById('keys');
  for (; shown < s.kept.length; shown++) {
    const img = document.createElement('img');
    img.src = 'key/' + shown + '.jpg';
    img.title = 'keyframe ' + shown + ', frame ' + s.kept[shown].frame + deg(s, s.kept[shown].frame);
    keys.appendChild(img);
  }
  const review = document.getElementById('review');
  review.replaceChildren(...s.capture_warnings.map(w => { const d = document.createElement('div'); d.textContent = w; return d; }));
  const warn = document.getElementById('warnings');
  warn.replaceChildren(...s.warnings.slice(-200).map(w => { const d = document.createElement('div'); d.textContent = w; return d; }));
  if (!s.capture_warnings.length && !s.warnings.length) {
    const d = document.createElement('div'); d.className = 'none'; d.textContent = 'no warnings'; review.appendChild(d);
  }
}
setInterval(tick, 500); tick();
</script></body></html>
"""


def _jpeg(image: np.ndarray, quality: int = 80) -> bytes:
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    return data.tobytes() if ok else b""


LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "[::1]")


def allowed_hosts(port: int) -> set[str]:
    """The ``Host`` headers the live page answers: a loopback name with this port."""
    return {f"{host}:{port}" for host in LOOPBACK_HOSTS}


class LiveView:
    """The page's state and its server; :meth:`update` after every frame."""

    def __init__(self, port: int, threshold: float):
        self.lock = threading.Lock()
        self.state = {"frames": 0, "ratio": None, "threshold": threshold, "trace": [], "kept": [],
                      "warnings": [], "stopped": "", "degrees_per_frame": None, "implied_step_deg": None,
                      "capture_warnings": [], "advice_pick": None, "advice_verdict": None}
        self.latest = b""
        self.keys: list[bytes] = []
        view = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self):  # noqa: N802 (the standard library's name)
                # DNS rebinding: a page from anywhere can point its own name at 127.0.0.1 and
                # read this one; only a request naming this machine's loopback host is answered.
                if (self.headers.get("Host") or "").strip().lower() not in allowed_hosts(view.port):
                    self.send_error(403, "unknown host: this page answers only http://127.0.0.1:PORT/")
                    return
                path = self.path.split("?", 1)[0]
                with view.lock:
                    if path in ("/", "/index.html"):
                        body, kind = PAGE.encode(), "text/html; charset=utf-8"
                    elif path == "/state.json":
                        body, kind = json.dumps(view.state).encode(), "application/json"
                    elif path == "/latest.jpg" and view.latest:
                        body, kind = view.latest, "image/jpeg"
                    elif path.startswith("/key/") and path.endswith(".jpg") and path[5:-4].isdigit() \
                            and int(path[5:-4]) < len(view.keys):
                        body, kind = view.keys[int(path[5:-4])], "image/jpeg"
                    else:
                        self.send_error(404)
                        return
                self.send_response(200)
                self.send_header("Content-Type", kind)
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, *args):  # quiet: the terminal shows the status line
                pass

        try:
            self.server = ThreadingHTTPServer(("127.0.0.1", port), Handler)
        except OSError as exc:
            from harness.errors import ConfigError

            raise ConfigError([f"--serve {port}: cannot serve on 127.0.0.1:{port} ({exc.strerror}); "
                               f"pick another port, or 0 for any free one"]) from None
        self.port = self.server.server_address[1]
        self.url = f"http://127.0.0.1:{self.port}/"
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    def start(self) -> "LiveView":
        self.thread.start()
        return self

    def update(self, assistant, image: np.ndarray | None, matched: np.ndarray | None,
               review: dict | None = None) -> None:
        """The state after the assistant's latest frame; ``image`` is its live-size copy,
        ``matched`` the pixel positions of its matches to the last keyframe and ``review`` the
        capture's degrees per frame, implied step, capture warnings and advisor's pick."""
        row = assistant.rows[-1]
        shown = None
        if image is not None:
            shown = image.copy()
            for x, y in (matched if matched is not None else []):
                cv2.circle(shown, (int(round(x)), int(round(y))), 3, (0, 200, 0), 1, cv2.LINE_AA)
        ratio = row.get("ratio")
        with self.lock:
            s = self.state
            s["frames"] = len(assistant.rows)
            s["ratio"] = ratio if ratio is not None and math.isfinite(ratio) else None
            # Appended, not rebuilt: a camera's run is as long as it lasts.
            s["trace"].extend(r["ratio"] if math.isfinite(r["ratio"]) else None
                              for r in assistant.rows[len(s["trace"]):])
            s["warnings"].extend(assistant.warnings[len(s["warnings"]):])
            s["stopped"] = assistant.done
            s.update(review or {})
            while len(self.keys) < len(assistant.keyframes):
                k = assistant.keyframes[len(self.keys)]
                thumb = k.thumbnail if k.thumbnail is not None else np.zeros((8, 8, 3), np.uint8)
                self.keys.append(_jpeg(thumb))
                s["kept"].append({"keyframe": k.row["keyframe"], "frame": k.row["frame"]})
            if shown is not None:
                self.latest = _jpeg(shown)

    def finish(self, stopped: str) -> None:
        with self.lock:
            self.state["stopped"] = stopped

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()
