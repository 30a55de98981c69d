"""``mocap view``'s page: one self-contained HTML file that plays a take in 3-D.

The take's world joint positions (float32, base64), parents, sides and tracked
flags are embedded in the page; a small Canvas 2D renderer written here (no
third-party script) draws bones, face points and a video body's 2-D landmarks (group
``image``, yellow: each on its pixel's ray, where the camera saw it) with an orbit camera, play and
pause, a scrubber with frame (1 to N) and time, and keys: space plays and pauses,
the arrows step a frame, F, S and R look from the front, the side and the start.
The figure is framed on every drawn joint of the take (carrier roots left out),
above the controls. Once the first frame is drawn the
page sets ``data-state="ready"``, ``data-joints`` and ``data-frames`` on
``<body>`` (``data-state="error"`` and ``data-error`` on a failure).
"""

from __future__ import annotations

import base64
import html
import json
import re

import numpy as np

from formats.motion import Motion
from mocap_cli import figure

TRACKED = 0.5  # confidence at or above which a sample is drawn as tracked

PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>
 body {{ margin: 0; overflow: hidden; background: #15171c; color: #ddd; font: 13px sans-serif; }}
 canvas {{ display: block; }}
 #bar {{ position: fixed; left: 0; right: 0; bottom: 0; display: flex; gap: 10px; align-items: center;
        padding: 8px 12px; background: rgba(0,0,0,.55); }}
 #scrub {{ flex: 1; }} button {{ width: 70px; }}
 #legend {{ position: fixed; top: 8px; left: 12px; opacity: .8; }}
 .l {{ color: #4aa3ff; }} .r {{ color: #ff6b5b; }} .i {{ color: #ffcd3c; }}
</style></head>
<body data-state="loading">
<canvas id="view"></canvas>
<div id="legend">{title} &middot; <span class="l">left</span> / <span class="r">right</span>{image} &middot;
 drag to orbit, wheel to zoom; faint: untracked &middot; keys: space play/pause, &larr; &rarr; step,
 F front, S side, R reset</div>
<div id="bar"><button id="play">pause</button><input id="scrub" type="range" min="0" value="0">
<span id="clock"></span></div>
<script id="take" type="application/json">{data}</script>
<script>
"use strict";
(function () {{
  const body = document.body;
  function fail(e) {{ body.dataset.state = "error"; body.dataset.error = String(e && e.message || e); }}
  try {{
    const take = JSON.parse(document.getElementById("take").textContent);
    const raw = atob(take.positions), bytes = new Uint8Array(raw.length);
    for (let i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);
    const pos = new Float32Array(bytes.buffer);
    const J = take.parents.length, F = take.times.length;
    if (pos.length !== F * J * 3) throw new Error("expected " + F * J * 3 + " coordinates, found " + pos.length);
    const tracked = atob(take.tracked);
    const canvas = document.getElementById("view"), ctx = canvas.getContext("2d");
    const scrub = document.getElementById("scrub"), clock = document.getElementById("clock");
    const play = document.getElementById("play");
    scrub.max = String(F - 1);
    const HOME = [0.6, 0.25];  // the starting orbit: yaw, pitch
    let yaw = HOME[0], pitch = HOME[1], zoom = 1, frame = 0, playing = F > 1, start = null;
    const c = take.center, size = take.size, bar = document.getElementById("bar");
    function project(x, y, z) {{
      x -= c[0]; y -= c[1]; z -= c[2];
      const cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
      const x1 = cy * x + sy * z, z1 = -sy * x + cy * z;
      const y2 = cp * y - sp * z1, z2 = sp * y + cp * z1;
      const room = canvas.height - bar.offsetHeight;  // the figure stays above the controls
      const d = 3 * size, s = Math.min(canvas.width, room) * 0.8 * zoom / size;
      const k = d / (d + z2);
      return [canvas.width / 2 + x1 * s * k, room / 2 - y2 * s * k, z2];
    }}
    function colour(j, alpha) {{
      const side = take.sides[j];
      const rgb = side === "l" ? "74,163,255" : side === "r" ? "255,107,91" : side === "i" ? "255,205,60" : "230,230,230";
      return "rgba(" + rgb + "," + alpha + ")";
    }}
    function draw() {{
      canvas.width = window.innerWidth; canvas.height = window.innerHeight;
      ctx.fillStyle = "#15171c"; ctx.fillRect(0, 0, canvas.width, canvas.height);
      const base = frame * J * 3, p = new Array(J);
      for (let j = 0; j < J; j++) p[j] = project(pos[base + 3 * j], pos[base + 3 * j + 1], pos[base + 3 * j + 2]);
      ctx.strokeStyle = "rgba(255,255,255,.08)"; ctx.beginPath();  // the floor grid, y = 0
      for (let g = -2; g <= 2; g++) {{
        const a = project(c[0] + g * size / 4, 0, c[2] - size / 2), b = project(c[0] + g * size / 4, 0, c[2] + size / 2);
        const e = project(c[0] - size / 2, 0, c[2] + g * size / 4), f = project(c[0] + size / 2, 0, c[2] + g * size / 4);
        ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.moveTo(e[0], e[1]); ctx.lineTo(f[0], f[1]);
      }}
      ctx.stroke();
      ctx.lineWidth = 3; ctx.lineCap = "round";
      for (let j = 0; j < J; j++) {{
        const q = take.parents[j], on = tracked.charCodeAt(frame * J + j) === 49;
        if (take.point[j]) {{
          ctx.fillStyle = colour(j, on ? 0.9 : 0.2);
          ctx.fillRect(p[j][0] - 1.5, p[j][1] - 1.5, 3, 3);
        }} else if (q >= 0) {{
          ctx.strokeStyle = colour(j, on ? 0.95 : 0.25);
          ctx.beginPath(); ctx.moveTo(p[q][0], p[q][1]); ctx.lineTo(p[j][0], p[j][1]); ctx.stroke();
        }}
      }}
      scrub.value = String(frame);
      clock.textContent = "frame " + (frame + 1) + " / " + F + "   " + take.times[frame].toFixed(3) + " s";
    }}
    function tick(now) {{
      if (playing && F > 1) {{
        if (start === null) start = now - (take.times[frame] - take.times[0]) * 1000;
        const t = take.times[0] + ((now - start) / 1000) % (take.times[F - 1] - take.times[0] || 1);
        let lo = 0, hi = F - 1;
        while (lo < hi) {{ const mid = (lo + hi + 1) >> 1; if (take.times[mid] <= t) lo = mid; else hi = mid - 1; }}
        frame = lo;
        draw();
      }}
      requestAnimationFrame(tick);
    }}
    function toggle() {{ playing = !playing; start = null; play.textContent = playing ? "pause" : "play"; }}
    function step(by) {{
      playing = false; play.textContent = "play"; frame = Math.max(0, Math.min(F - 1, frame + by)); draw();
    }}
    function look(y, p) {{ yaw = y; pitch = p; zoom = 1; draw(); }}
    play.onclick = toggle;
    window.onkeydown = (e) => {{
      const key = e.key.toLowerCase(), act = {{
        " ": toggle, "arrowleft": () => step(-1), "arrowright": () => step(1),
        "f": () => look(0, 0), "s": () => look(Math.PI / 2, 0), "r": () => look(HOME[0], HOME[1])}}[key];
      if (act) {{ act(); e.preventDefault(); }}
    }};
    if (!playing) play.textContent = "play";
    scrub.oninput = () => {{ frame = Number(scrub.value); playing = false; play.textContent = "play"; draw(); }};
    let drag = null;
    canvas.onmousedown = (e) => {{ drag = [e.clientX, e.clientY]; }};
    window.onmouseup = () => {{ drag = null; }};
    window.onmousemove = (e) => {{
      if (!drag) return;
      yaw += (e.clientX - drag[0]) * 0.01; pitch = Math.max(-1.4, Math.min(1.4, pitch + (e.clientY - drag[1]) * 0.01));
      drag = [e.clientX, e.clientY]; draw();
    }};
    canvas.onwheel = (e) => {{ zoom *= e.deltaY < 0 ? 1.1 : 1 / 1.1; e.preventDefault(); draw(); }};
    window.onresize = draw;
    draw();
    body.dataset.joints = String(J);
    body.dataset.frames = String(F);
    body.dataset.state = "ready";
    requestAnimationFrame(tick);
  }} catch (e) {{ fail(e); }}
}})();
</script></body></html>
"""


def page(motion: Motion, title: str) -> str:
    """The HTML page of ``motion``: world positions (metres, Y up) embedded as float32."""
    if motion.frames == 0:
        raise ValueError("the take has no frames to show")
    _, wp = motion.world()
    pts = wp.astype(np.float32)
    sk = motion.skeleton
    carried = figure.carriers(motion)
    lo, hi = figure.bounds(wp, [j for j in range(len(sk)) if j not in carried] or [0])
    has_children = np.zeros(len(sk), dtype=bool)
    has_children[sk.parents[sk.parents >= 0]] = True
    face = set(int(i) for i in motion.groups.get("face", []))
    image = set(int(i) for i in motion.groups.get("image", []))
    data = {
        "parents": [-1 if p in carried else int(p) for p in sk.parents],  # a carrier root's bone is not drawn
        "sides": ["i" if j in image else {"left": "l", "right": "r"}.get(figure.side(n), "")
                  for j, n in enumerate(sk.names)],
        "point": [bool(j in face | image and not has_children[j]) for j in range(len(sk))],
        "times": motion.times.tolist(),
        "center": ((lo + hi) / 2).tolist(),
        "size": float(max(np.max(hi - lo), 0.5)),
        "positions": base64.b64encode(np.ascontiguousarray(pts).tobytes()).decode(),
        "tracked": base64.b64encode(((motion.confidence >= TRACKED).astype(np.uint8) + 48).tobytes()).decode(),  # "0"/"1"
    }
    text = json.dumps(data, separators=(",", ":"))
    text = re.sub(r"</", r"<\\/", text)  # never closes the script element
    said = ' / <span class="i">the camera\'s 2-D landmarks</span>' if image else ""
    return PAGE.format(title=html.escape(title), data=text, image=said)
