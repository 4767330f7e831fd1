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
#keys img { height: 80px; margin: 2px; border: 1px solid #999; }
#warnings { color: #a40000; font-size: 13px; max-height: 160px; overflow-y: auto; }
</style></head>
<body>
<h2>harness capture</h2>
<div id="top">
  <img id="latest" alt="latest frame">
  <div id="status">waiting for frames</div>
</div>
<h3>match ratio to the last keyframe</h3>
<svg id="trace" width="900" height="160"></svg>
<h3>kept frames</h3><div id="keys"></div>
<h3>warnings</h3><div id="warnings"></div>
<script>
let shown = 0;
async function tick() {
  const r = await fetch('state.json', {cache: 'no-store'});
  const s = await r.json();
  document.getElementById('status').innerHTML =
    `frames seen <b>${s.frames}</b><br>kept <b>${s.kept.length}</b><br>` +
    `ratio <b>${s.ratio === null ? '-' : s.ratio.toFixed(2)}</b> / threshold ${s.threshold.toFixed(2)}<br>` +
    `${s.stopped ? 'stopped: ' + s.stopped : 'capturing'}`;
  document.getElementById('latest').src = 'latest.jpg?f=' + s.frames;
  const svg = document.getElementById('trace'), w = 900, h = 160, n = Math.max(s.trace.length, 2);
  const y = v => h - 8 - Math.min(v, 1.2) / 1.2 * (h - 16);
  let pts = s.trace.map((v, i) => v === null ? '' : `${(i / (n - 1) * w).toFixed(1)},${y(v).toFixed(1)}`).join(' ');
  let kept = s.kept.map(k => `<line x1="${k.frame / (n - 1) * w}" x2="${k.frame / (n - 1) * w}" y1="0" y2="${h}" stroke="#2a7" stroke-width="1"/>`).join('');
  svg.innerHTML = kept + `<line x1="0" x2="${w}" y1="${y(s.threshold)}" y2="${y(s.threshold)}" stroke="#c00" stroke-dasharray="4"/>` +
    `<polyline fill="none" stroke="#225" stroke-width="1.5" points="${pts}"/>`;
  const keys = document.getElementById('keys');
  for (; shown < s.kept.length; shown++) {
    const img = document.createElement('img');
    img.src = 'key/' + shown + '.jpg';
    img.title = 'keyframe ' + shown + ', frame ' + s.kept[shown].frame;
    keys.appendChild(img);
  }
  document.getElementById('warnings').innerHTML = s.warnings.slice(-200).map(w => `<div>${w}</div>`).join('');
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
                      "warnings": [], "stopped": ""}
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

    def update(self, assistant, image: np.ndarray | None, matched: np.ndarray | None) -> None:
        """The state after the assistant's latest frame; ``image`` is its live-size copy and
        ``matched`` the pixel positions of its matches to the last keyframe."""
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
