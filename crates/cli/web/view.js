// Drawing: 3D stick figures on a 2D canvas (perspective, orbit camera) and
// feature strips. No dependencies.

const J = 22; // canonical joints per frame
const LEFT = '#2858d2', RIGHT = '#d23232', MID = '#282828';

/** The orbit camera every figure shares. */
export class Camera {
  constructor() { this.yaw = 0.5; this.pitch = 0.22; this.zoom = 1; }
}

/** Sizes a canvas's backing store to its CSS box (device pixels). */
function fit(canvas) {
  const r = window.devicePixelRatio || 1;
  const w = Math.max(1, Math.round(canvas.clientWidth * r)), h = Math.max(1, Math.round(canvas.clientHeight * r));
  if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  return r;
}

/** One clip drawn as a stick figure; `range` is [first, last] frame played. */
export class Figure {
  constructor(canvas, motion, info, camera, range) {
    this.canvas = canvas; this.m = motion; this.info = info; this.camera = camera;
    const n = motion.frames;
    this.first = Math.max(0, Math.min(n - 1, range ? range[0] : 0));
    this.last = Math.max(this.first, Math.min(n - 1, range ? range[1] : n - 1));
    let top = 0;
    const P = motion.positions;
    for (let i = 1; i < P.length; i += 3) top = Math.max(top, P[i]);
    this.height = Math.max(top, 1e-6);
    this.frame = this.first;
  }
  /** Seconds the played range lasts. */
  duration() { return (this.last - this.first + 1) / this.m.frame_rate; }
  /** The frame shown at time t (held on the last frame past the end). */
  frameAt(t) { return Math.min(this.last, this.first + Math.floor(t * this.m.frame_rate + 1e-9)); }

  draw(frame) {
    this.frame = frame;
    const c = this.canvas, r = fit(c), g = c.getContext('2d');
    const W = c.width, H = c.height, P = this.m.positions, base = frame * J * 3;
    g.clearRect(0, 0, W, H);
    const cam = this.camera, h = this.height;
    const tx = P[base], tz = P[base + 2], ty = h * 0.5;
    const cy = Math.cos(cam.yaw), sy = Math.sin(cam.yaw), cp = Math.cos(cam.pitch), sp = Math.sin(cam.pitch);
    const D = 3.4 * h, f = Math.min(H * 2.9, W * 3.6) * cam.zoom;
    const proj = (x, y, z) => {
      x -= tx; y -= ty; z -= tz;
      const x1 = x * cy - z * sy, z1 = x * sy + z * cy;
      const y2 = y * cp - z1 * sp, z2 = y * sp + z1 * cp;
      const d = Math.max(D * 0.05, D - z2), s = f / d;
      return [W / 2 + x1 * s, H * 0.5 - y2 * s, d];
    };
    // Ground grid around the figure, fixed in the world so that travel shows.
    const step = h / 3, ext = 2.2 * h;
    g.lineWidth = 1 * r; g.strokeStyle = '#dde1ea';
    const x0 = Math.floor((tx - ext) / step) * step, z0 = Math.floor((tz - ext) / step) * step;
    g.beginPath();
    for (let x = x0; x <= tx + ext; x += step) {
      const a = proj(x, 0, tz - ext), b = proj(x, 0, tz + ext); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]);
    }
    for (let z = z0; z <= tz + ext; z += step) {
      const a = proj(tx - ext, 0, z), b = proj(tx + ext, 0, z); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]);
    }
    g.stroke();
    // Shadow of the root on the ground.
    const sh = proj(P[base], 0, P[base + 2]);
    g.fillStyle = 'rgba(0,0,0,0.12)'; g.beginPath(); g.ellipse(sh[0], sh[1], 0.12 * h * f / sh[2], 0.04 * h * f / sh[2], 0, 0, 7); g.fill();
    const pt = j => proj(P[base + 3 * j], P[base + 3 * j + 1], P[base + 3 * j + 2]);
    const pts = []; for (let j = 0; j < J; j++) pts.push(pt(j));
    // Far bones first.
    const bones = this.info.bones.map(([a, b, side]) => ({ a, b, side, d: (pts[a][2] + pts[b][2]) / 2 }));
    bones.sort((u, v) => v.d - u.d);
    g.lineCap = 'round';
    for (const { a, b, side } of bones) {
      g.strokeStyle = side === 1 ? LEFT : side === -1 ? RIGHT : MID;
      g.lineWidth = Math.max(1.5, 0.022 * h * f / pts[a][2]);
      g.beginPath(); g.moveTo(pts[a][0], pts[a][1]); g.lineTo(pts[b][0], pts[b][1]); g.stroke();
    }
    const [hi, ti] = this.info.head, ph = pts[hi], pq = pts[ti];
    const rad = Math.max(2 * r, Math.hypot(ph[0] - pq[0], ph[1] - pq[1]) / 2);
    g.lineWidth = 1.5 * r; g.strokeStyle = MID; g.fillStyle = '#fff';
    g.beginPath(); g.arc((ph[0] + pq[0]) / 2, (ph[1] + pq[1]) / 2, rad, 0, 7); g.fill(); g.stroke();
  }
}

/** Renders poses (numbers, bit i = feature i+1) as a 39-row strip into an offscreen canvas. */
export function stripImage(poses, nFeatures) {
  const n = Math.max(1, poses.length), img = document.createElement('canvas');
  img.width = n; img.height = nFeatures;
  const g = img.getContext('2d'), data = g.createImageData(n, nFeatures);
  for (let t = 0; t < poses.length; t++) {
    let p = poses[t];
    for (let i = 0; i < nFeatures; i++) {
      const on = Math.floor(p / 2 ** i) % 2 === 1;
      const k = 4 * (i * n + t);
      const v = on ? [35, 50, 74] : (i % 2 ? [242, 244, 248] : [250, 251, 253]);
      data.data[k] = v[0]; data.data[k + 1] = v[1]; data.data[k + 2] = v[2]; data.data[k + 3] = 255;
    }
  }
  g.putImageData(data, 0, 0);
  return img;
}

/** True when feature i (0-based) holds in pose p. */
export function fires(p, i) { return Math.floor(p / 2 ** i) % 2 === 1; }

/**
 * Draws a strip image into `canvas` with a cursor at `frame`; `labels`
 * (feature names) are drawn on the left when given; [first, last] is shaded
 * when it is not the whole clip.
 */
export function drawStrip(canvas, img, frame, labels, range) {
  const r = fit(canvas), g = canvas.getContext('2d'), W = canvas.width, H = canvas.height;
  g.clearRect(0, 0, W, H);
  const lw = labels ? 175 * r : 0, rows = img.height, n = img.width;
  g.imageSmoothingEnabled = false;
  g.drawImage(img, 0, 0, n, rows, lw, 0, W - lw, H);
  if (labels) {
    g.fillStyle = '#333'; g.textBaseline = 'middle';
    g.font = `${Math.min(11, H / rows - 1) * r}px system-ui, sans-serif`;
    labels.forEach((s, i) => g.fillText(`F${i + 1} ${s}`, 2 * r, (i + 0.5) * H / rows));
  }
  const x = t => lw + (t / n) * (W - lw);
  if (range && (range[0] > 0 || range[1] < n - 1)) {
    g.fillStyle = 'rgba(255,255,255,0.6)';
    g.fillRect(lw, 0, x(range[0]) - lw, H);
    g.fillRect(x(range[1] + 1), 0, W - x(range[1] + 1), H);
  }
  // The current frame: its column shaded, a line through its middle.
  const cw = (W - lw) / n;
  g.fillStyle = 'rgba(230,120,0,0.3)';
  g.fillRect(x(frame), 0, cw, H);
  g.fillStyle = 'rgba(230,120,0,0.95)';
  g.fillRect(x(frame) + cw / 2 - r, 0, 2 * r, H);
}
