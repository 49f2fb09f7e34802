"""An interactive 3-D view of a shape's quad meshes: one self-contained HTML file (WebGL, the mesh
data inline as base64, no script or data fetched at view time), linked from the report.

Each method's quads are coloured by scaled Jacobian like the report's pictures (red 0 or below,
green 1), with their edges; buttons switch methods, a drag turns the model about its up axis and
tilts it, the wheel zooms. The model is turned so its detected up axis
(:func:`layoutopt.camera.detect_up`) points up on screen. pyvista's ``export_html`` needs the
trame web stack, which is not installed here; this file needs only a browser.
"""

from __future__ import annotations

import base64
import html
import json
import sys
from collections.abc import Mapping

import numpy as np

from layoutopt.camera import detect_up, fan_triangles

#: Colour stops of the scaled Jacobian (matplotlib's RdYlGn at 0, 0.25, 0.5, 0.75, 1).
SJ_STOPS = np.array(
    [
        [0.647, 0.0, 0.149],
        [0.976, 0.557, 0.322],
        [1.0, 1.0, 0.749],
        [0.525, 0.796, 0.4],
        [0.0, 0.408, 0.216],
    ]
)


def sj_colors(sj: np.ndarray) -> np.ndarray:
    """RGB ``(m, 3)`` of scaled Jacobians ``(m,)`` clipped to ``[0, 1]``."""
    x = np.clip(np.asarray(sj, dtype=np.float64), 0.0, 1.0) * (len(SJ_STOPS) - 1)
    i = np.minimum(x.astype(int), len(SJ_STOPS) - 2)
    w = (x - i)[:, None]
    return (1 - w) * SJ_STOPS[i] + w * SJ_STOPS[i + 1]


def mesh_buffers(V: np.ndarray, Q: np.ndarray, sj: np.ndarray, R: np.ndarray) -> dict:
    """WebGL buffers of one quad mesh: per triangle corner position, face normal and colour
    (flat shading), and the quad edges as line segments; base64 float32, in the frame ``R``
    ``(3, 3)`` turns the model into (up = +y), centred and scaled to unit radius."""
    Q = np.asarray(Q, dtype=np.int64)
    P = np.asarray(V, dtype=np.float64) @ R.T
    tris = fan_triangles(Q)
    quad_of_tri = np.repeat(np.arange(len(Q)), Q.shape[1] - 2)
    T = P[tris]
    n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    color = sj_colors(sj)[quad_of_tri]
    edges = np.stack([Q, np.roll(Q, -1, axis=1)], axis=2).reshape(-1, 2)
    return {
        "position": _b64(T.reshape(-1, 3)),
        "normal": _b64(np.repeat(n, 3, axis=0)),
        "color": _b64(np.repeat(color, 3, axis=0)),
        "lines": _b64(P[edges].reshape(-1, 3)),
    }


def viewer_html(title: str, meshes: Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray]]) -> str:
    """The viewer page of ``meshes`` ``{method: (V (n, 3), Q (m, 4), scaled Jacobian (m,))}``."""
    V0, Q0, _ = next(iter(meshes.values()))
    R = _upright_frame(detect_up(V0, fan_triangles(Q0)))
    allP = np.concatenate([np.asarray(V) @ R.T for V, _, _ in meshes.values()])
    centre = 0.5 * (allP.min(axis=0) + allP.max(axis=0))
    radius = float(np.linalg.norm(allP - centre, axis=1).max())
    data = {}
    for name, (V, Q, sj) in meshes.items():
        Vn = (np.asarray(V) @ R.T - centre) / radius
        data[name] = {
            **mesh_buffers(Vn, Q, sj, np.eye(3)),
            "label": f"{name}: {len(Q):,} quads, SJ min {np.min(sj):.2f}, mean {np.mean(sj):.2f}",
        }
    return _PAGE.replace("__TITLE__", html.escape(title)).replace("__DATA__", json.dumps(data))


def _upright_frame(up: np.ndarray) -> np.ndarray:
    """A rotation ``(3, 3)`` taking ``up`` to +y."""
    up = np.asarray(up, dtype=np.float64)
    x = np.cross(up, [0.0, 0.0, 1.0]) if abs(up[2]) < 0.9 else np.cross(up, [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    z = np.cross(x, up)
    return np.stack([x, up, z])


def _b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype="<f4").tobytes()).decode()


_PAGE = """<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>__TITLE__</title>
<style>
body { margin: 0; font: 14px system-ui, sans-serif; background: #fff; }
#bar { position: absolute; top: 8px; left: 8px; right: 8px; }
#bar button { margin: 0 4px 4px 0; padding: 3px 9px; }
#bar button.on { background: #1f77b4; color: #fff; }
#label { margin-top: 4px; }
#legend { position: absolute; bottom: 10px; left: 50%; transform: translateX(-50%);
  width: 320px; text-align: center; font-size: 12px; }
#ramp { height: 12px; background: linear-gradient(to right, #a50026, #f98e52, #ffffbf,
  #86cb66, #006837); }
canvas { display: block; width: 100vw; height: 100vh; }
</style></head>
<body><canvas id="c"></canvas>
<div id="bar"><b>__TITLE__</b> <span id="buttons"></span><div id="label"></div>
<div>drag: turn, wheel: zoom</div></div>
<div id="legend"><div id="ramp"></div>scaled Jacobian: 0 or below (red) to 1 (green)</div>
<script>
const DATA = __DATA__;
function floats(b64) {
  const s = atob(b64), u = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) u[i] = s.charCodeAt(i);
  return new Float32Array(u.buffer);
}
const canvas = document.getElementById("c");
const gl = canvas.getContext("webgl", {antialias: true});
function shader(type, src) {
  const s = gl.createShader(type); gl.shaderSource(s, src); gl.compileShader(s); return s;
}
function program(vs, fs) {
  const p = gl.createProgram();
  gl.attachShader(p, shader(gl.VERTEX_SHADER, vs));
  gl.attachShader(p, shader(gl.FRAGMENT_SHADER, fs));
  gl.linkProgram(p); return p;
}
const faceProg = program(
  "attribute vec3 p, n, c; uniform mat4 m, r; varying vec3 col;" +
  "void main() { gl_Position = m * vec4(p, 1.0); vec3 nn = normalize((r * vec4(n, 0.0)).xyz);" +
  " col = c * (0.35 + 0.65 * abs(nn.z)); }",
  "precision mediump float; varying vec3 col; void main() { gl_FragColor = vec4(col, 1.0); }");
const lineProg = program(
  "attribute vec3 p; uniform mat4 m; void main() { gl_Position = m * vec4(p, 1.0);" +
  " gl_Position.z -= 0.0005 * gl_Position.w; }",
  "precision mediump float; void main() { gl_FragColor = vec4(0.1, 0.1, 0.1, 1.0); }");
function buffer(b64) {
  const b = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, b);
  const f = floats(b64); gl.bufferData(gl.ARRAY_BUFFER, f, gl.STATIC_DRAW);
  return {b: b, n: f.length / 3};
}
const meshes = {};
for (const name in DATA) {
  const d = DATA[name];
  meshes[name] = {p: buffer(d.position), n: buffer(d.normal), c: buffer(d.color),
                  l: buffer(d.lines), label: d.label};
}
let current = Object.keys(DATA)[0], yaw = 0.0, pitch = 0.15, dist = 4.2;
function attrib(prog, name, buf) {
  const loc = gl.getAttribLocation(prog, name);
  gl.bindBuffer(gl.ARRAY_BUFFER, buf.b);
  gl.enableVertexAttribArray(loc); gl.vertexAttribPointer(loc, 3, gl.FLOAT, false, 0, 0);
}
function mul(A, B) {  // 4 x 4, column-major
  const C = new Float32Array(16);
  for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) {
    let v = 0; for (let k = 0; k < 4; k++) v += A[k * 4 + r] * B[c * 4 + k]; C[c * 4 + r] = v;
  }
  return C;
}
function rotation() {  // turn about the up axis (yaw), then tilt towards the viewer (pitch)
  const cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
  const Ry = [cy, 0, -sy, 0, 0, 1, 0, 0, sy, 0, cy, 0, 0, 0, 0, 1];
  const Rx = [1, 0, 0, 0, 0, cp, sp, 0, 0, -sp, cp, 0, 0, 0, 0, 1];
  return mul(Rx, Ry);
}
function matrix() {
  const f = 1 / Math.tan(0.26), near = 0.05, far = 20, asp = canvas.width / canvas.height;
  const P = [f / asp, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) / (near - far), -1,
             0, 0, 2 * far * near / (near - far), 0];
  const T = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, -dist, 1];
  return mul(P, mul(T, rotation()));
}
function draw() {
  canvas.width = canvas.clientWidth * devicePixelRatio;
  canvas.height = canvas.clientHeight * devicePixelRatio;
  gl.viewport(0, 0, canvas.width, canvas.height);
  gl.clearColor(1, 1, 1, 1); gl.enable(gl.DEPTH_TEST);
  gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
  const m = meshes[current], mat = matrix();
  gl.useProgram(faceProg);
  gl.uniformMatrix4fv(gl.getUniformLocation(faceProg, "m"), false, mat);
  gl.uniformMatrix4fv(gl.getUniformLocation(faceProg, "r"), false, rotation());
  attrib(faceProg, "p", m.p); attrib(faceProg, "n", m.n); attrib(faceProg, "c", m.c);
  gl.drawArrays(gl.TRIANGLES, 0, m.p.n);
  gl.useProgram(lineProg);
  gl.uniformMatrix4fv(gl.getUniformLocation(lineProg, "m"), false, mat);
  attrib(lineProg, "p", m.l);
  gl.drawArrays(gl.LINES, 0, m.l.n);
  document.getElementById("label").textContent = m.label;
}
const buttons = document.getElementById("buttons");
for (const name in DATA) {
  const b = document.createElement("button"); b.textContent = name;
  b.onclick = () => { current = name; for (const x of buttons.children) x.className = "";
                      b.className = "on"; draw(); };
  if (name === current) b.className = "on";
  buttons.appendChild(b);
}
let drag = null;
canvas.onmousedown = (e) => { drag = [e.clientX, e.clientY]; };
window.onmouseup = () => { drag = null; };
window.onmousemove = (e) => {
  if (!drag) return;
  yaw += (e.clientX - drag[0]) * 0.01;
  pitch = Math.max(-1.5, Math.min(1.5, pitch + (e.clientY - drag[1]) * 0.01));
  drag = [e.clientX, e.clientY]; draw();
};
canvas.onwheel = (e) => { e.preventDefault(); dist = Math.max(1.2, Math.min(10,
  dist * Math.exp(e.deltaY * 0.001))); draw(); };
window.onresize = draw;
draw();
</script></body></html>
"""


def main(argv: list[str] | None = None) -> int:
    """``python -m pipeline.viewer --names ... --quads ... --title T --out viewer.html``."""
    import argparse
    from pathlib import Path

    from layoutopt.errors import MeshError
    from layoutopt.files import atomic_write_text
    from layoutopt.io import read_obj_polygons
    from layoutopt.quads.quality import quad_quality
    from pipeline import run_script

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--names", nargs="+", required=True, help="method of each quad mesh")
    p.add_argument("--quads", nargs="+", required=True, type=Path, help="quad mesh OBJ per method")
    p.add_argument("--title", default="quad meshes")
    p.add_argument("--out", required=True, type=Path)
    a = p.parse_args(argv)

    def body() -> None:
        meshes = {}
        for name, path in zip(a.names, a.quads, strict=True):
            V, Q = read_obj_polygons(path, MeshError, "quad mesh")
            Q = np.asarray(Q, dtype=np.int64)
            meshes[name] = (V, Q, quad_quality(V, Q).scaled_jacobian)
        atomic_write_text(a.out, viewer_html(a.title, meshes))

    return run_script("viewer", body)


if __name__ == "__main__":
    sys.exit(main())
