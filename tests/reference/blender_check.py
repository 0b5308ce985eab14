"""A Specula glTF export rendered by Blender, against the approximation it carries.

For each material (a measurement file or a material file here), `specula get X --format
gltf` writes the .glb and `--format openpbr` the approximation's parameters. Blender
(PyPI `bpy`, Cycles on the CPU) imports the .glb with its own glTF importer and renders
the sphere under one sun lamp with the Mitsuba harness's camera (pinhole on +z, 30°
vertical field of view, the light 41° off the view axis, black world, direct light
only). The reference is the approximation's BRDF as docs/exports.md writes it, evaluated
here in numpy (not Specula's Rust) per pixel at 4 x 4 points: L = rho(l, v) cos(theta_l) E.
Reported over the sphere away from its silhouette (view angle below 80°): mean |d|
(sum |Blender - reference| / sum reference) and brightness (sum Blender / sum reference).

Not in the test command: bpy is a 1.6 GB install (a ~400 MB download) for one check,
and a cold CI run is near its limit. Run it as a benchmark:

    scripts/venv.sh blender "bpy==4.2.0" "numpy==1.26.4"   # prints the venv
    VENV/bin/python tests/reference/blender_check.py --specula target/debug/specula \\
        --out target/blender ../shared/data/acryl_blue.brdf ../shared/data/paper_white_rgb.bsdf

Writes OUT/NAME.png (Blender | reference | |d|), OUT/blender.json and prints a table;
exits 1 when a mean |d| is past --bound.
"""

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import bpy
import numpy as np
from mathutils import Vector

SIZE = 96
FOV_Y_DEG = 30.0
CAMERA_Z = 4.0
LIGHT = np.array([-0.45, 0.5, 1.0]) / np.linalg.norm([-0.45, 0.5, 1.0])
SUPERSAMPLE = 4
RIM_DEG = 80.0


def f0_of_ior(ior):
    return ((ior - 1.0) / (ior + 1.0)) ** 2


def ggx_spec(roughness, nl, nv, nh):
    a = max(roughness, 0.02) ** 2
    a2 = a * a
    d = a2 / (math.pi * (nh * nh * (a2 - 1.0) + 1.0) ** 2)
    lam = lambda c: (-1.0 + np.sqrt(1.0 + a2 * np.maximum(1.0 - c * c, 0.0) / (c * c))) / 2.0
    return d / (1.0 + lam(nl) + lam(nv)) / (4.0 * nl * nv)


def rho(p, nl, nv, nh, vh):
    """docs/exports.md's BRDF, per channel: arrays of cosines in, (..., 3) out."""
    schlick = (1.0 - vh) ** 5
    spec = ggx_spec(p["specular_roughness"], nl, nv, nh)
    out = []
    for c in range(3):
        f0 = min(f0_of_ior(p["specular_ior"]) * p["specular_color"][c], 1.0) * p["specular_weight"]
        fd = f0 + (p["specular_weight"] - f0) * schlick
        bc = p["base_color"][c]
        dielectric = (1.0 - fd) * p["base_weight"] * bc / math.pi + fd * spec
        metal = (bc + (1.0 - bc) * schlick) * spec
        out.append((1.0 - p["base_metalness"]) * dielectric + p["base_metalness"] * metal)
    base = np.stack(out, axis=-1)
    if p["coat_weight"] > 0.0:
        fc0 = f0_of_ior(p["coat_ior"])
        fc = (p["coat_weight"] * (fc0 + (1.0 - fc0) * schlick))[..., None]
        coat = ggx_spec(p["coat_roughness"], nl, nv, nh)[..., None]
        base = (1.0 - fc) * base + fc * coat
    return base


def reference(p):
    """The approximation on the sphere: (image, mask of pixels inside the rim)."""
    n = SIZE * SUPERSAMPLE
    t = math.tan(math.radians(FOV_Y_DEG) / 2.0)
    u = ((np.arange(n) + 0.5) / n * 2.0 - 1.0) * t
    x, y = np.meshgrid(u, -u)
    d = np.stack([x, y, -np.ones_like(x)], axis=-1)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    o = np.array([0.0, 0.0, CAMERA_Z])
    b = d @ o
    disc = b * b - (o @ o - 1.0)
    hit = disc > 0
    s = -b - np.sqrt(np.maximum(disc, 0.0))
    pos = o + s[..., None] * d
    nrm = pos / np.linalg.norm(pos, axis=-1, keepdims=True)
    v = -d
    nl = np.clip(nrm @ LIGHT, 0.0, 1.0)
    nv = np.clip(np.sum(nrm * v, axis=-1), 1e-6, 1.0)
    h = LIGHT + v
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    nh = np.clip(np.sum(nrm * h, axis=-1), 0.0, 1.0)
    vh = np.clip(np.sum(v * h, axis=-1), 0.0, 1.0)
    lit = hit & (nl > 0)
    radiance = np.zeros(nl.shape + (3,))
    r = rho(p, np.where(lit, nl, 1.0), nv, nh, vh)
    radiance[lit] = (r * nl[..., None])[lit]
    inside = hit & (np.degrees(np.arccos(nv)) < RIM_DEG)
    img = radiance.reshape(SIZE, SUPERSAMPLE, SIZE, SUPERSAMPLE, 3).mean(axis=(1, 3))
    mask = inside.reshape(SIZE, SUPERSAMPLE, SIZE, SUPERSAMPLE).all(axis=(1, 3))
    return img, mask


def blender(glb, out_exr, samples):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=glb)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.cycles.max_bounces = 1
    scene.render.resolution_x = SIZE
    scene.render.resolution_y = SIZE
    scene.render.film_transparent = False
    scene.cycles.filter_width = 1.0  # a box-like pixel filter, as the reference averages
    world = bpy.data.worlds.new("black")
    world.color = (0.0, 0.0, 0.0)
    scene.world = world
    # Blender is z-up; the glTF importer turns glTF's +y up into +z and +z into -y. The
    # harness's camera frame (x right, y up, z towards the camera) is Blender's
    # (x, z, -y).
    to_blender = lambda a: Vector((a[0], -a[2], a[1]))
    cam = bpy.data.cameras.new("camera")
    cam.sensor_fit = "VERTICAL"
    cam.angle_y = math.radians(FOV_Y_DEG)
    cam_obj = bpy.data.objects.new("camera", cam)
    scene.collection.objects.link(cam_obj)
    cam_obj.location = to_blender([0.0, 0.0, CAMERA_Z])
    cam_obj.rotation_euler = (math.radians(90.0), 0.0, 0.0)
    scene.camera = cam_obj
    sun = bpy.data.lights.new("sun", type="SUN")
    sun.energy = 1.0  # irradiance E = 1 W/m² normal to the light
    sun.angle = 0.0
    sun_obj = bpy.data.objects.new("sun", sun)
    scene.collection.objects.link(sun_obj)
    # A sun shines along its local -z: +z points towards the light.
    sun_obj.rotation_euler = to_blender(LIGHT).to_track_quat("Z", "Y").to_euler()
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.filepath = out_exr
    t0 = time.time()
    bpy.ops.render.render(write_still=True)
    seconds = time.time() - t0
    image = bpy.data.images.load(out_exr)
    px = np.array(image.pixels[:], dtype=np.float64).reshape(SIZE, SIZE, 4)[::-1, :, :3]
    return px, seconds


def save_png(path, blender_img, ref, mask):
    top = max(ref[mask].max(), 1e-9)
    tone = lambda a: np.clip(a / top, 0.0, 1.0) ** (1 / 2.2)
    diff = np.abs(blender_img - ref).mean(axis=-1) / top
    heat = np.stack([np.clip(diff * 10, 0, 1)] * 3, axis=-1) * mask[..., None]
    row = np.concatenate([tone(blender_img), tone(ref), heat], axis=1)
    img = bpy.data.images.new("out", width=row.shape[1], height=row.shape[0], alpha=True)
    rgba = np.concatenate([row, np.ones(row.shape[:2] + (1,))], axis=-1)[::-1]
    img.pixels[:] = rgba.astype(np.float32).ravel()
    img.filepath_raw = path
    img.file_format = "PNG"
    img.save()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--specula", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--samples", type=int, default=256)
    ap.add_argument("--bound", type=float, default=0.15, help="largest mean |d| accepted")
    ap.add_argument("materials", nargs="+")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    work = tempfile.mkdtemp(prefix="specula-blender-")
    rows, failed = [], False
    for material in args.materials:
        name = os.path.basename(material)
        glb = os.path.join(work, name + ".glb")
        subprocess.run([args.specula, "get", material, "--format", "gltf", "-o", glb], check=True)
        approx = json.loads(
            subprocess.run([args.specula, "get", material, "--format", "openpbr"], check=True, capture_output=True, text=True).stdout
        )
        ref, mask = reference(approx["surface"])
        img, seconds = blender(glb, os.path.join(work, name + ".exr"), args.samples)
        mean_d = float(np.abs(img - ref)[mask].sum() / max(ref[mask].sum(), 1e-12))
        brightness = float(img[mask].sum() / max(ref[mask].sum(), 1e-12))
        save_png(os.path.join(args.out, name + ".png"), img, ref, mask)
        rows.append({"material": name, "mean_abs_d": mean_d, "brightness": brightness,
                     "render_s": seconds, "samples": args.samples, "surface": approx["surface"]})
        failed |= mean_d > args.bound
    with open(os.path.join(args.out, "blender.json"), "w") as f:
        json.dump(rows, f, indent=1)
    print(f"bpy {bpy.app.version_string}, Cycles CPU, {SIZE}² px, {args.samples} spp")
    print("| material | mean abs d | brightness | render (s) |")
    print("|---|---|---|---|")
    for r in rows:
        print(f"| {r['material']} | {r['mean_abs_d']:.2%} | {r['brightness']:.3f} | {r['render_s']:.1f} |")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
