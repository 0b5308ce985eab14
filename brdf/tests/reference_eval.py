#!/usr/bin/env python3
"""Independent reference values for Specula's readers of real measured data.

Usage: reference_eval.py rgl FILE.bsdf      -> one line "r g b" per direction pair
       reference_eval.py cornell FILE.brdf  -> the first rows converted to RGB

Direction pairs are read from stdin as "theta_i phi_i theta_o phi_o" (radians).
The RGL evaluation follows the published description of EPFL's powitacq_rgb loader
(Dupuy & Jakob 2018) with numpy, written from the format description, not from the
Rust code: bilinear interpolants over [0,1]^2, linear in the incident angles, and the
marginal-conditional inversion of the VNDF. The Cornell conversion integrates the
spectra against CIE 1931 x, y, z under D65 (10 nm table) into linear sRGB.
"""
import struct
import sys

import numpy as np


def read_tensor(path):
    data = open(path, "rb").read()
    assert data[:12] == b"tensor_file\x00"
    (n,) = struct.unpack_from("<I", data, 14)
    pos, fields = 18, {}
    types = {1: "u1", 2: "i1", 3: "<u2", 4: "<i2", 5: "<u4", 6: "<i4", 7: "<u8", 8: "<i8", 9: "<f2", 10: "<f4", 11: "<f8"}
    for _ in range(n):
        (ln,) = struct.unpack_from("<H", data, pos); pos += 2
        name = data[pos:pos + ln].decode(); pos += ln
        (nd,) = struct.unpack_from("<H", data, pos); pos += 2
        dt = data[pos]; pos += 1
        (off,) = struct.unpack_from("<Q", data, pos); pos += 8
        shape = struct.unpack_from("<%dQ" % nd, data, pos); pos += 8 * nd
        count = int(np.prod(shape)) if nd else 1
        fields[name] = np.frombuffer(data, dtype=types[dt], count=count, offset=off).reshape(shape)
    return fields


def param_corners(values_list, params):
    """[(weight, index tuple)] over the 2^d neighbouring parameter slices."""
    corners = [(1.0, ())]
    for values, p in zip(values_list, params):
        values = np.asarray(values, dtype=np.float64)
        if len(values) == 1:
            corners = [(w, idx + (0,)) for w, idx in corners]
            continue
        i = int(np.clip(np.searchsorted(values, p, side="right") - 1, 0, len(values) - 2))
        t = float(np.clip((p - values[i]) / (values[i + 1] - values[i]), 0.0, 1.0))
        corners = [(w * ww, idx + (ii,)) for w, idx in corners for ww, ii in ((1 - t, i), (t, i + 1)) if ww != 0.0]
    return corners


def bilinear(grid, pos):
    ny, nx = grid.shape
    fx, fy = pos[0] * (nx - 1), pos[1] * (ny - 1)
    ix, iy = min(int(fx), nx - 2), min(int(fy), ny - 2)
    wx, wy = fx - ix, fy - iy
    return ((1 - wy) * ((1 - wx) * grid[iy, ix] + wx * grid[iy, ix + 1])
            + wy * ((1 - wx) * grid[iy + 1, ix] + wx * grid[iy + 1, ix + 1]))


def rgl_eval(f, ti, pi, to, po):
    wi = np.array([np.sin(ti) * np.cos(pi), np.sin(ti) * np.sin(pi), np.cos(ti)])
    wo = np.array([np.sin(to) * np.cos(po), np.sin(to) * np.sin(po), np.cos(to)])
    if wi[2] <= 0 or wo[2] <= 0:
        return [0.0, 0.0, 0.0]
    wm = (wi + wo) / np.linalg.norm(wi + wo)
    theta_i, phi_i = np.arccos(wi[2]), np.arctan2(wi[1], wi[0])
    theta_m, phi_m = np.arccos(wm[2]), np.arctan2(wm[1], wm[0])
    u = lambda theta: np.sqrt(theta * 2 / np.pi)
    v = lambda phi: (phi + np.pi) / (2 * np.pi)
    u_wi = (u(theta_i), v(phi_i))
    uy = v(phi_m - phi_i)
    u_wm = (u(theta_m), uy - np.floor(uy))
    params = [f["phi_i"], f["theta_i"]]
    corners = param_corners(params, [phi_i, theta_i])
    sample = invert_interpolated(f["vndf"], corners, u_wm)
    scale = bilinear(f["ndf"].astype(np.float64), u_wm) / (4 * bilinear(f["sigma"].astype(np.float64), u_wi))
    out = []
    for c in range(3):
        cs = param_corners(params + [[0.0, 1.0, 2.0]], [phi_i, theta_i, float(c)])
        val = sum(w * bilinear(f["rgb"][idx].astype(np.float64), sample) for w, idx in cs)
        out.append(max(0.0, val) * scale)
    return out


def invert_interpolated(vndf, corners, pos):
    """The loader interpolates each normalised table (density, row CDFs, marginal)
    across parameter slices, then inverts with the interpolated tables."""
    tables = []
    for w, idx in corners:
        d = vndf[idx].astype(np.float64)
        cond = np.concatenate([np.zeros((d.shape[0], 1)), np.cumsum(0.5 * (d[:, 1:] + d[:, :-1]), axis=1)], axis=1)
        row = cond[:, -1]
        marg = np.concatenate([[0.0], np.cumsum(0.5 * (row[1:] + row[:-1]))])
        k = 1.0 / marg[-1]
        tables.append((w, d * k, cond * k, marg * k))
    d = sum(w * t for w, t, _, _ in tables)
    cond = sum(w * c for w, _, c, _ in tables)
    marg = sum(w * m for w, _, _, m in tables)
    ny, nx = d.shape
    fx, fy = pos[0] * (nx - 1), pos[1] * (ny - 1)
    ix, iy = min(int(fx), nx - 2), min(int(fy), ny - 2)
    sx, sy = fx - ix, fy - iy
    c0 = (1 - sy) * d[iy, ix] + sy * d[iy + 1, ix]
    c1 = (1 - sy) * d[iy, ix + 1] + sy * d[iy + 1, ix + 1]
    x = sx * (c0 + 0.5 * sx * (c1 - c0)) + (1 - sy) * cond[iy, ix] + sy * cond[iy + 1, ix]
    x /= (1 - sy) * cond[iy, -1] + sy * cond[iy + 1, -1]
    y = sy * (cond[iy, -1] + 0.5 * sy * (cond[iy + 1, -1] - cond[iy, -1])) + marg[iy]
    return x, y


# CIE 1931 2-degree x, y, z and D65 at 10 nm, 380-730 nm (CIE 15).
CIE = np.array([
    [380, 0.001368, 0.000039, 0.006450, 49.9755], [390, 0.004243, 0.000120, 0.020050, 54.6482],
    [400, 0.014310, 0.000396, 0.067850, 82.7549], [410, 0.043510, 0.001210, 0.207400, 91.4860],
    [420, 0.134380, 0.004000, 0.645600, 93.4318], [430, 0.283900, 0.011600, 1.385600, 86.6823],
    [440, 0.348280, 0.023000, 1.747060, 104.865], [450, 0.336200, 0.038000, 1.772110, 117.008],
    [460, 0.290800, 0.060000, 1.669200, 117.812], [470, 0.195360, 0.090980, 1.287640, 114.861],
    [480, 0.095640, 0.139020, 0.812950, 115.923], [490, 0.032010, 0.208020, 0.465180, 108.811],
    [500, 0.004900, 0.323000, 0.272000, 109.354], [510, 0.009300, 0.503000, 0.158200, 107.802],
    [520, 0.063270, 0.710000, 0.078250, 104.790], [530, 0.165500, 0.862000, 0.042160, 107.689],
    [540, 0.290400, 0.954000, 0.020300, 104.405], [550, 0.433450, 0.994950, 0.008750, 104.046],
    [560, 0.594500, 0.995000, 0.003900, 100.000], [570, 0.762100, 0.952000, 0.002100, 96.3342],
    [580, 0.916300, 0.870000, 0.001650, 95.7880], [590, 1.026300, 0.757000, 0.001100, 88.6856],
    [600, 1.062200, 0.631000, 0.000800, 90.0062], [610, 1.002600, 0.503000, 0.000340, 89.5991],
    [620, 0.854450, 0.381000, 0.000190, 87.6987], [630, 0.642400, 0.265000, 0.000050, 83.2886],
    [640, 0.447900, 0.175000, 0.000020, 83.6992], [650, 0.283500, 0.107000, 0.000000, 80.0268],
    [660, 0.164900, 0.061000, 0.000000, 80.2146], [670, 0.087400, 0.032000, 0.000000, 82.2778],
    [680, 0.046770, 0.017000, 0.000000, 78.2842], [690, 0.022700, 0.008210, 0.000000, 69.7213],
    [700, 0.011359, 0.004102, 0.000000, 71.6091], [710, 0.005790, 0.002091, 0.000000, 74.3490],
    [720, 0.002899, 0.001047, 0.000000, 61.6040], [730, 0.001440, 0.000520, 0.000000, 69.8856],
])
XYZ_TO_SRGB = np.array([[3.2404542, -1.5371385, -0.4985314], [-0.9692660, 1.8760108, 0.0415560], [0.0556434, -0.2040259, 1.0572252]])


def cornell_rows(path, count):
    nums = []
    for line in open(path):
        nums += line.split("#")[0].split()
    n = int(float(nums[0]))
    wl = np.array([float(x) for x in nums[1:1 + n]])
    rest = np.array([float(x) for x in nums[1 + n:]]).reshape(-1, 4 + n)
    w = np.stack([np.interp(wl, CIE[:, 0], CIE[:, k] * CIE[:, 4], left=0, right=0) for k in (1, 2, 3)], axis=1)
    edges = np.concatenate([[wl[0]], 0.5 * (wl[1:] + wl[:-1]), [wl[-1]]])
    w = w * np.diff(edges)[:, None]
    w /= w[:, 1].sum()
    for row in rest[:count]:
        rgb = np.maximum(XYZ_TO_SRGB @ (row[4:] @ w), 0.0)
        print(" ".join("%.17g" % v for v in list(row[:4]) + list(rgb)))


if __name__ == "__main__":
    kind, path = sys.argv[1], sys.argv[2]
    if kind == "rgl":
        f = read_tensor(path)
        for line in sys.stdin:
            if line.strip():
                ti, pi, to, po = map(float, line.split())
                print(" ".join("%.9g" % v for v in rgl_eval(f, ti, pi, to, po)))
    elif kind == "cornell":
        cornell_rows(path, int(sys.argv[3]) if len(sys.argv) > 3 else 20)
