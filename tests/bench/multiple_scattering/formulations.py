#!/usr/bin/env python3
"""Multiple-scattering formulations measured against the path tracer (issue 18): a prototype.

Which approximation the slicer should carry is decided by measurement, so this script tries
several on the frames `bench_multiple_scattering --dump DIR` writes (per lighting: the extinction
per voxel, the single-scattering reference frame, the path tracer's frame and its per-pixel
variance, the camera and the light). Each formulation adds a multiple-scattering term M to the
single-scattering reference frame S (DESIGN.md's integral, computed by reference::render):

    L = S + integral T_eye sigma w [ source of orders >= 2 ] dt,

marched here through the same grid. Its error is the relative RMSE of L against the path
tracer P, with P's own noise taken out (sqrt(rmse^2 - sum var / sum P^2), the expected squared
error of an unbiased P being its variance), and the ratio of mean radiances, sum L / sum P.

Formulations (all from the phase function's g, the albedo w and the extinction: no free knob
unless said so):
  forward, f        delta-scaled shadows: the light reaching a point is exp(-int sigma (1 - w f))
                    instead of exp(-int sigma), scattered toward the eye by the full phase
                    function (similarity theory: a fraction f of each scattering treated as not
                    scattered; f = g^2 is delta-Eddington's, f = g the similarity limit). This is
                    the most that light carried forward from slice to slice can give, with or
                    without a blur (Kniss et al.'s indirect buffer): it has no light scattered
                    back toward the light.
  diffusion, floor  delta-Eddington diffusion on a grid of half the volume's resolution: the
                    diffuse fluence phi from -div(D grad phi) + sigma_a phi = Q0 - div(3 D Q1),
                    Q0 the light scattered out of the delta-scaled beam, Q1 = g* Q0 its first
                    moment along the beam, D = 1 / (3 sigma_tr), Marshak conditions on the box;
                    the eye sees w (phi + 3 g F.s) / 4pi, F = -D grad phi + 3 D Q1. Empty space
                    has no sigma_tr: it is floored (a free knob, here to show how much it moves).
  fld, f, beam      the same with flux-limited diffusion (Levermore-Pomraning: D = lambda(R) /
                    sigma_tr, R = |grad phi| / (sigma_tr phi)), which free-streams in empty space
                    instead of diffusing: no floor; a few fixed-point iterations on D. `beam`:
                    how the delta-scaled beam's excess over the exact beam is scattered toward
                    the eye (Scene.beam_excess). The grid has half the volume's resolution
                    unless "grid /k" says otherwise.

    python3 tests/bench/multiple_scattering/formulations.py DIR
DIR holds back-lit.* and front-lit.* from build/tests/bench/bench_multiple_scattering
--samples 4096 --frames 1 --dump DIR (about 70 s; the path tracer's noise 2.3% and 6.0% there).
"""
import json
import math
import sys
import time

import numpy as np


def load(base):
    m = json.load(open(base + ".json"))
    n = m["dims"]
    side = int(round(np.sqrt(np.fromfile(base + ".pt", dtype=np.float32).size / 4)))
    sig = np.fromfile(base + ".sigma", dtype=np.float64).reshape(n[2], n[1], n[0])  # [z, y, x]
    frame = lambda ext: np.fromfile(base + ext, dtype=np.float32).reshape(side, side, 4)
    return m, sig, frame(".pt"), frame(".ptvar"), frame(".ss")


def trilinear(grid, h, p):
    """Cell-centred grid [z, y, x] over the box [-h, h], clamped to its edge, at points p."""
    n = np.array(grid.shape[::-1])
    u = np.clip((p / (2 * h) + 0.5) * n - 0.5, 0, n - 1 - 1e-9)
    i = np.floor(u).astype(int)
    f = u - i
    j = np.minimum(i + 1, n - 1)
    fx, fy, fz = f[..., 0], f[..., 1], f[..., 2]
    c = lambda z, y, x: grid[z, y, x]
    x0, y0, z0, x1, y1, z1 = i[..., 0], i[..., 1], i[..., 2], j[..., 0], j[..., 1], j[..., 2]
    lo = (c(z0, y0, x0) * (1 - fx) + c(z0, y0, x1) * fx) * (1 - fy) + (
        c(z0, y1, x0) * (1 - fx) + c(z0, y1, x1) * fx) * fy
    hi = (c(z1, y0, x0) * (1 - fx) + c(z1, y0, x1) * fx) * (1 - fy) + (
        c(z1, y1, x0) * (1 - fx) + c(z1, y1, x1) * fx) * fy
    return lo * (1 - fz) + hi * fz


def box_span(o, d, h):
    inv = 1 / np.where(np.abs(d) < 1e-30, 1e-30, d)
    t0, t1 = (-h - o) * inv, (h - o) * inv
    return np.maximum(np.max(np.minimum(t0, t1), -1), 0), np.min(np.maximum(t0, t1), -1)


def depth_to_light(sig, h, pts, l, step):
    """Optical depth of `sig` from each point toward the light (+l) to the box."""
    _, tf = box_span(pts, np.broadcast_to(l, pts.shape), h)
    tau = np.zeros(pts.shape[:-1])
    for k in range(int(np.ceil(tf.max() / step)) + 1):
        tau += trilinear(sig, h, pts + (k + 0.5) * step * l) * np.clip(tf - k * step, 0, step)
    return tau


def centres(n, h):
    ax = [(np.arange(n[a]) + 0.5) / n[a] * 2 * h[a] - h[a] for a in range(3)]
    z, y, x = np.meshgrid(ax[2], ax[1], ax[0], indexing="ij")
    return np.stack([x, y, z], -1)


def hg(c, g):
    return (1 - g * g) / (4 * np.pi * (1 + g * g - 2 * g * c) ** 1.5)


def rays(m, side):
    px, py = np.meshgrid(np.arange(side), np.arange(side))
    nx, ny = 2 * (px + 0.5) / side - 1, 1 - 2 * (py + 0.5) / side  # camera.glsl
    f, r, u = (np.array(m[k]) for k in ("forward", "right", "up"))
    d = f + r * (nx[..., None] * m["scale"] * m["aspect"]) + u * (ny[..., None] * m["scale"])
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    return np.broadcast_to(np.array(m["position"]), d.shape), d


def eye_integral(sig, h, o, d, source, step):
    """integral T_eye sigma source(x, d) dt, each step in closed form for its sigma."""
    tn, tf = box_span(o, d, h)
    L, T = np.zeros(o.shape[:-1]), np.ones(o.shape[:-1])
    for k in range(int(np.ceil((tf - tn).max() / step)) + 1):
        w = np.clip(tf - tn - k * step, 0, step)
        p = o + (tn + (k + 0.5) * step)[..., None] * d
        s = trilinear(sig, h, p)
        L += T * (1 - np.exp(-s * w)) * source(p, d)
        T *= np.exp(-s * w)
    return L


def block_mean(a, k):
    s = a.shape
    return a.reshape(s[0] // k, k, s[1] // k, k, s[2] // k, k).mean(axis=(1, 3, 5))


def face_mean(v, ax):  # ax 0: x (last array axis)
    a0, a1 = [slice(None)] * 3, [slice(None)] * 3
    a0[2 - ax], a1[2 - ax] = slice(None, -1), slice(1, None)
    return 0.5 * (v[tuple(a0)] + v[tuple(a1)])


def solve_diffusion(D, sa, q0, jv, dx, tol=1e-7, maxit=20000):
    """Finite volumes: -div(D grad phi) + sa phi = q0 - div(J), J = jv (cell vectors, face
    means), Marshak on the box (outward flux phi / 2); Jacobi-preconditioned CG."""
    A, V = dx * dx, dx**3
    ks = []
    diag = sa * V
    for ax in range(3):
        a0, a1 = [slice(None)] * 3, [slice(None)] * 3
        a0[2 - ax], a1[2 - ax] = slice(None, -1), slice(1, None)
        a0, a1 = tuple(a0), tuple(a1)
        k = A * 2 * D[a0] * D[a1] / (D[a0] + D[a1]) / dx
        diag[a0] += k
        diag[a1] += k
        ks.append((a0, a1, k))
        for e in (0, -1):
            s = [slice(None)] * 3
            s[2 - ax] = e
            diag[tuple(s)] += A / (dx / (2 * D[tuple(s)]) + 2.0)
    b = q0 * V
    for ax, (a0, a1, _) in enumerate(ks):
        jf = face_mean(jv[ax], ax) * A
        b[a0] -= jf
        b[a1] += jf

    def apply(p):
        r = diag * p
        for a0, a1, k in ks:
            r[a1] -= k * p[a0]
            r[a0] -= k * p[a1]
        return r

    x = np.zeros_like(b)
    r = b.copy()
    z = r / diag
    p = z.copy()
    rz, bn = np.sum(r * z), np.sqrt(np.sum(b * b))
    for it in range(maxit):
        ap = apply(p)
        al = rz / np.sum(p * ap)
        x += al * p
        r -= al * ap
        if np.sqrt(np.sum(r * r)) < tol * bn:
            break
        z = r / diag
        rz2 = np.sum(r * z)
        p = z + (rz2 / rz) * p
        rz = rz2
    return x


class Scene:
    def __init__(self, base):
        self.m, self.sig, self.pt, self.ptv, self.ss = load(base)
        m = self.m
        self.h = np.array(m["box_half"])
        self.n = np.array(m["dims"])
        self.dx = 2 * self.h[0] / self.n[0]
        self.l = np.array(m["light"]) / np.linalg.norm(m["light"])
        self.E, self.w, self.g = m["radiance"], m["albedo"], m["g"]
        self.X = centres(self.n, self.h)
        self.Tc = np.exp(-depth_to_light(self.sig, self.h, self.X, self.l, self.dx / 2))
        self.o, self.d = rays(m, self.pt.shape[0])

    def beam(self, f):
        """delta-scaled transmittance toward the light and the scaled albedo and g."""
        w, g = self.w, self.g
        sg = self.sig * (1 - w * f)
        ts = np.exp(-depth_to_light(sg, self.h, self.X, self.l, self.dx / 2)) if f > 0 else self.Tc
        return sg, ts, w * (1 - f) / (1 - w * f), (g - f) / (1 - f)

    def frame(self, source):
        return self.ss[..., 0] + eye_integral(self.sig, self.h, self.o, self.d, source, self.dx / 2)

    def forward(self, f):
        _, ts, _, _ = self.beam(f)
        E, w, g, h, l, tc = self.E, self.w, self.g, self.h, self.l, self.Tc
        return self.frame(lambda p, d: w * E * (trilinear(ts, h, p) - trilinear(tc, h, p)) *
                          hg(np.sum(d * l, -1), g))

    def beam_excess(self, ts, f, beam):
        """What the delta-scaled beam adds to the exact one at each point, scattered toward the
        eye: with the full phase function ("g"); with HG(g^2), the phase function of light
        scattered twice, as the excess is light scattered at least once already ("g2"); or
        order by order ("orders"): the excess exp(-tau (1 - w f)) - exp(-tau) is
        exp(-tau (1 - w f)) times the Poisson probabilities of n >= 1 forward scatterings at
        mean w f tau, each seen through HG(g^(n+1))."""
        E, w, g, h, l, tc = self.E, self.w, self.g, self.h, self.l, self.Tc
        if beam != "orders":
            ge = g if beam == "g" else g * g
            return lambda p, d: E * (trilinear(ts, h, p) - trilinear(tc, h, p)) * hg(
                np.sum(d * l, -1), ge)
        tau = -np.log(np.maximum(tc, 1e-300))

        def orders(p, d):
            lam, c = w * f * trilinear(tau, h, p), np.sum(d * l, -1)
            acc = np.zeros_like(lam)
            for n in range(1, 60):
                log_pmf = -lam + n * np.log(np.maximum(lam, 1e-300)) - math.lgamma(n + 1)
                acc += np.exp(log_pmf) * hg(c, g ** (n + 1))
            return E * trilinear(ts, h, p) * acc

        return orders

    def diffusion(self, f, floor=None, k=2, picard=6, beam="g", eye_flux=True):
        sg, ts, ws, gs = self.beam(f)
        E, w, g, h, l = self.E, self.w, self.g, self.h, self.l
        sgk, q0, dxk = block_mean(sg, k), block_mean(ws * sg * E * ts, k), self.dx * k
        s_tr, sa = np.maximum(sgk * (1 - ws * gs), 1e-3), sgk * (1 - ws)
        if floor is not None:
            s_tr = np.maximum(s_tr, floor)
        D = 1 / (3 * np.maximum(s_tr, 4.0 if floor is None else floor))
        for _ in range(1 if floor is not None else picard):
            jv = [3 * D * gs * q0 * -l[a] for a in range(3)]
            phi = solve_diffusion(D, sa, q0, jv, dxk)
            if floor is None:  # flux limiter, damped fixed point
                gr = np.gradient(phi, dxk)
                R = np.sqrt(sum(x * x for x in gr)) / (s_tr * np.maximum(phi, 1e-12))
                D = np.sqrt(D * (2 + R) / (6 + 3 * R + R * R) / s_tr)
        gr = np.gradient(phi, dxk)
        F = [-D * gr[2 - a] + jv[a] for a in range(3)]
        excess = self.beam_excess(ts, f, beam)

        def source(p, d):
            fd = sum(trilinear(F[a], h, p) * -d[..., a] for a in range(3))
            return w * ((trilinear(phi, h, p) + 3 * g * fd * eye_flux) / (4 * np.pi) + excess(p, d))

        return self.frame(source)

    def error(self, L):
        P, var = self.pt[..., 0], self.ptv[..., 0]
        e2 = np.sum((L - P) ** 2) / np.sum(P * P) - np.sum(var) / np.sum(P * P)
        return np.sqrt(max(e2, 0.0)), L.sum() / P.sum()


def main():
    base = sys.argv[1] if len(sys.argv) > 1 else "/tmp/ms"
    scenes = {name: Scene(f"{base}/{name}") for name in ("back-lit", "front-lit")}
    rows = [("single scattering (S)", lambda s: s.ss[..., 0])]
    for f, fn in (("g^2", lambda g: g * g), ("g", lambda g: g)):
        rows.append((f"forward, f = {f}", lambda s, fn=fn: s.forward(fn(s.g))))
    for floor in (2.0, 4.0, 8.0):
        rows.append((f"diffusion, f = g^2, floor {floor:g}",
                     lambda s, fl=floor: s.diffusion(s.g * s.g, floor=fl)))
    for f, fn in (("g^2", lambda g: g * g), ("g", lambda g: g)):
        for beam in ("g", "g2", "orders"):
            rows.append((f"fld, f = {f}, beam {beam}",
                         lambda s, fn=fn, b=beam: s.diffusion(fn(s.g), beam=b)))
    for k in (1, 4):
        rows.append((f"fld, f = g, beam g2, grid /{k}",
                     lambda s, k=k: s.diffusion(s.g, beam="g2", k=k)))
    print(f"{'formulation':34s} " + " ".join(f"{n + ' rmse':>15s} {'ratio':>6s}" for n in scenes)
          + "   seconds")
    for label, make in rows:
        t0 = time.time()
        cells = []
        for s in scenes.values():
            e, ratio = s.error(make(s))
            cells.append(f"{e:15.3f} {ratio:6.3f}")
        print(f"{label:34s} " + " ".join(cells) + f"   {time.time() - t0:7.1f}", flush=True)


if __name__ == "__main__":
    main()
