"""Specula against Mitsuba 3, the reference renderer: one scene definition drives both.

Every case is a unit sphere at the origin seen by a pinhole camera on +z, under one
directional light or a constant white environment, on a black background. Specula renders
it with `specula preview --scene-file S --linear` (linear radiance, OpenEXR); Mitsuba 3
(`scalar_rgb`) renders the same scene, with:

- its own `diffuse` plugin for Lambert;
- a Python BSDF per analytic model, written from the model's published formula in
  models.py (not from Specula's code);
- its `measured` plugin for an RGL `.bsdf` file, wrapped so that it is made reciprocal
  as Specula's import makes it (fr = 1/2 [S(v,l)/cos l + S(l,v)/cos v], where S is the
  plugin's value, fr * cos of its second direction);
- the `path` integrator under the constant environment (a furnace test).

Specula renders 4 x 4 points a pixel, averaged, as Mitsuba's box filter averages its
samples over the pixel. The images are compared over the sphere, away from its silhouette (the pixel's view
angle below 80 deg, where Specula's mesh and Mitsuba's analytic sphere agree) and, for
measured data, inside the import's cut-off (both angles below 80 deg of the 85 deg cut):

- `mean |d|`: sum |Specula - Mitsuba| / sum Mitsuba over those pixels and channels;
- `brightness`: sum Specula / sum Mitsuba;
- furnace cases average the pixels in rings of equal view angle first (the directional
  albedo, which is all a furnace image holds), so that Monte Carlo noise does not swamp
  a 1 % bound.

Usage: mitsuba_harness.py --specula target/debug/specula --data ../shared/data --out DIR
[--case NAME ...] [--list]. Writes DIR/<case>.png (Mitsuba | Specula | |d| heat map),
DIR/results.json and DIR/results.md, and exits 1 when a case is past its bound.
"""

import argparse
import itertools
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import mitsuba as mi
import numpy as np

mi.set_variant("scalar_rgb")
mi.set_log_level(mi.LogLevel.Error)

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import models  # noqa: E402

SIZE = 96
FOV_Y_DEG = 30.0
CAMERA = [0.0, 0.0, 4.0]
# Towards the light: up and to the left of the camera, 41 deg off the view axis.
LIGHT = np.array([-0.45, 0.5, 1.0]) / np.linalg.norm([-0.45, 0.5, 1.0])
# Specula shades the centre of each pixel; Mitsuba's box filter averages over the
# pixel. Specula renders SUPERSAMPLE² points a pixel, averaged, so that both images
# estimate the same pixel integral (it matters on sharp highlights).
SUPERSAMPLE = 4
RIM_DEG = 80.0
CUTOFF_MARGIN_DEG = 80.0


# --- Mitsuba BSDFs -------------------------------------------------------------------


def _vec(w):
    return (float(w.x), float(w.y), float(w.z))


class CosineSampled(mi.BSDF):
    """A glossy reflection sampled by the cosine (correct for any f_r, if noisier):
    subclasses give `eval`, the value f_r(wi, wo)·cos(theta_o) Mitsuba expects."""

    def __init__(self, props):
        mi.BSDF.__init__(self, props)
        self.m_components = [mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide]
        self.m_flags = self.m_components[0]

    def sample(self, ctx, si, sample1, sample2, active=True):
        wo = mi.warp.square_to_cosine_hemisphere(sample2)
        bs = mi.BSDFSample3f()
        bs.wo = wo
        bs.pdf = mi.warp.square_to_cosine_hemisphere_pdf(wo)
        bs.eta = 1.0
        bs.sampled_type = int(mi.BSDFFlags.GlossyReflection)
        bs.sampled_component = 0
        if bs.pdf <= 0.0 or si.wi.z <= 0.0:
            return (bs, mi.Color3f(0.0))
        return (bs, self.eval(ctx, si, wo) / bs.pdf)

    def pdf(self, ctx, si, wo, active=True):
        if si.wi.z <= 0.0 or wo.z <= 0.0:
            return 0.0
        return mi.warp.square_to_cosine_hemisphere_pdf(wo)

    def eval_pdf(self, ctx, si, wo, active=True):
        return (self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active))

    def to_string(self):
        return type(self).__name__


class FormulaBSDF(CosineSampled):
    """f_r from models.py."""

    def __init__(self, props, fr):
        CosineSampled.__init__(self, props)
        self.fr = fr

    def eval(self, ctx, si, wo, active=True):
        wi = si.wi
        if wi.z <= 0.0 or wo.z <= 0.0:
            return mi.Color3f(0.0)
        r, g, b = self.fr(_vec(wo), _vec(wi))
        return mi.Color3f(r * wo.z, g * wo.z, b * wo.z)


class ReciprocalMeasured(CosineSampled):
    """Mitsuba's `measured` plugin, made reciprocal the way Specula's import is.

    The plugin's value S(wi, wo) carries cos(theta_o): fr(wi, wo) = S(wi, wo)/cos(theta_o).
    Its fr is not reciprocal, so Specula tabulates the mean over both orders; this does
    the same on Mitsuba's side: fr = 1/2 [S(wi, wo)/cos(o) + S(wo, wi)/cos(i)].
    """

    def __init__(self, props, filename, import_v1=False):
        CosineSampled.__init__(self, props)
        self.inner = mi.load_dict({"type": "measured", "filename": filename})
        self.import_v1 = import_v1

    def _s(self, ctx, si, wo):
        # The RGB plugin does not clamp out-of-gamut (negative) entries; powitacq does.
        value = self.inner.eval(ctx, si, wo)
        return mi.Color3f(max(value[0], 0.0), max(value[1], 0.0), max(value[2], 0.0))

    def eval(self, ctx, si, wo, active=True):
        wi = si.wi
        if wi.z <= 0.0 or wo.z <= 0.0:
            return mi.Color3f(0.0)
        forward = self._s(ctx, si, wo)
        swapped = mi.SurfaceInteraction3f(si)
        swapped.wi = wo
        backward = self._s(ctx, swapped, wi)
        if self.import_v1:
            # Specula's import before v2, for the control case: S taken for fr.
            fr = 0.5 * (forward + backward)
        else:
            fr = 0.5 * (forward / wo.z + backward / wi.z)
        return fr * wo.z


_plugins = itertools.count()


def _plugin(factory):
    """Registers a Python BSDF under a fresh plugin name; the dict that loads it."""
    name = "harness_bsdf_%d" % next(_plugins)
    mi.register_bsdf(name, factory)
    return {"type": name}


def formula_bsdf(model, terms):
    """A Mitsuba BSDF evaluating `model` with `terms` (models.py)."""
    fr = models.brdf(model, terms)
    return _plugin(lambda props: FormulaBSDF(props, fr))


def reciprocal_measured(path, import_v1=False):
    return _plugin(lambda props: ReciprocalMeasured(props, path, import_v1))


# --- The cases -------------------------------------------------------------------------


def rgb(v):
    return [float(v)] * 3 if np.isscalar(v) else [float(x) for x in v]


def param_string(value):
    return ",".join(repr(float(x)) for x in (value if isinstance(value, list) else [value]))


class Case:
    """One comparison: Specula's material, Mitsuba's BSDF, the light and the bound."""

    def __init__(self, name, what, bound, specula_material, mitsuba_bsdf, light="sun",
                 measured=None, material_file=None, spp=16, cutoff=False, role="check",
                 prepare=None):
        self.name = name
        self.what = what
        self.bound = bound
        self.specula_material = specula_material
        self.mitsuba_bsdf = mitsuba_bsdf
        self.light = light
        self.measured = measured
        self.material_file = material_file
        self.spp = spp
        self.cutoff = cutoff
        # "check": must be within its bound; "control": must land past it (it shows the
        # comparison can fail); "info": reported, never failed.
        self.role = role
        # Run before rendering, with (work dir, specula binary): makes the files a case
        # needs (a fit, an export) with the CLI.
        self.prepare = prepare


def analytic_case(name, model, params, bound=0.01):
    """`params`: the model's parameters as docs/analytic-format.md names them."""
    terms = [dict(params)]
    if model == "lafortune":
        lobe = params["lobe"]
        terms = [{"kd": rgb(params["kd"]), "c_xy": lobe[0], "c_z": lobe[1],
                  "exponent": lobe[2], "weight": rgb(lobe[3])}]
    else:
        for k, v in params.items():
            if k in ("kd", "ks", "rd", "rs"):
                terms[0][k] = rgb(v)
    spec = {"kind": "analytic", "model": model,
            "params": {k: param_string(v) for k, v in params.items()}}
    return Case(name, f"{model}, {json.dumps(params)}", bound, spec,
                lambda: formula_bsdf(model, terms))


def two_lobe_document():
    lobes = [
        {"kd": [0.1, 0.15, 0.2], "ks": [0.45, 0.45, 0.45], "alpha": 0.45, "f0": 0.04},
        {"kd": [0.0, 0.0, 0.0], "ks": [0.6, 0.6, 0.6], "alpha": 0.12, "f0": 0.04},
    ]
    doc = {
        "format": "specula-analytic", "version": 1, "name": "two-lobe ggx",
        "model": "ggx", "lobes": lobes,
        "provenance": {
            "source_sha256": "0" * 64, "source_format": "merl_binary",
            "settings": {"lobes": 2, "shared_lobe": True, "objective": "ngan",
                         "max_samples": 1, "time_budget_s": 1.0},
            "errors": [{"channel": c, "e2_raw": 0.0, "einf_raw": 0.0} for c in "rgb"],
            "parameters": 10, "starts": 1, "evaluations": 1, "wall_ms": 0.0,
            "stopped_because": "converged", "generator": "tests/reference/mitsuba_harness.py",
        },
    }
    return doc, lobes


def cases(data_dir):
    out = [
        Case("lambert", "Lambert, kd = 0.5 (Mitsuba's own `diffuse`)", 0.005,
             {"kind": "analytic", "model": "lambert", "params": {"kd": "0.5"}},
             lambda: {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.5}}),
        analytic_case("ggx", "ggx", {"kd": [0.1, 0.2, 0.3], "ks": 0.8, "alpha": 0.25, "f0": 0.04}),
        analytic_case("cook-torrance", "cook-torrance",
                      {"kd": [0.2, 0.12, 0.08], "ks": 0.7, "roughness": 0.3, "f0": 0.05}),
        analytic_case("ward", "ward", {"kd": [0.15, 0.2, 0.1], "ks": 0.12, "alpha": 0.2}),
        analytic_case("blinn-phong", "blinn-phong",
                      {"kd": [0.2, 0.1, 0.1], "ks": 0.6, "exponent": 60.0, "f0": 0.04}),
        analytic_case("ashikhmin-shirley", "ashikhmin-shirley",
                      {"rd": [0.3, 0.2, 0.1], "rs": 0.05, "exponent": 80.0}),
        analytic_case("lafortune", "lafortune",
                      {"kd": [0.15, 0.15, 0.25], "lobe": [-1.0, 1.0, 20.0, 0.5]}),
    ]
    doc, lobes = two_lobe_document()
    out.append(Case("two-lobe-ggx", "GGX, two lobes (alpha 0.45 and 0.12), a material file", 0.01,
                    {"kind": "library", "id": "file"},
                    lambda: formula_bsdf("ggx", lobes), material_file=doc))
    for stem in ("paper_white_rgb", "cc_ibiza_sunset_rgb"):
        path = os.path.join(data_dir, stem + ".bsdf")
        out.append(Case(f"rgl-{stem}", f"RGL {stem}.bsdf: Specula's import against Mitsuba's `measured`, "
                        "both made reciprocal", 0.03,
                        {"kind": "measured", "material_id": "file"},
                        (lambda p: lambda: reciprocal_measured(p))(path),
                        measured=path, cutoff=True))
    for stem in ("paper_white_rgb", "cc_ibiza_sunset_rgb"):
        path = os.path.join(data_dir, stem + ".bsdf")
        out.append(Case(f"info-rgl-raw-{stem}", f"information: Specula's {stem} against Mitsuba's `measured` "
                        "as it is (not reciprocal): the size of the reciprocity choice", 0.03,
                        {"kind": "measured", "material_id": "file"},
                        (lambda p: lambda: {"type": "measured", "filename": p})(path),
                        measured=path, cutoff=True, role="info"))
    paper = os.path.join(data_dir, "paper_white_rgb.bsdf")
    out.append(Case("control-rgl-import-v1", "control: Specula's paper_white_rgb against Mitsuba "
                    "rendering the BRDF of the import before v2 (S taken for fr)", 0.03,
                    {"kind": "measured", "material_id": "file"},
                    lambda: reciprocal_measured(paper, import_v1=True),
                    measured=paper, cutoff=True, role="control"))
    # Exports: the file `specula get --format rgl` writes, rendered by Mitsuba's own
    # `measured` plugin, against Specula's render of what was exported.
    ggx_terms = {"kd": [0.1, 0.2, 0.3], "ks": [0.8, 0.8, 0.8], "alpha": 0.3, "f0": 0.04}
    export_doc, _ = two_lobe_document()
    export_doc = dict(export_doc, name="ggx for export", lobes=[ggx_terms],
                      provenance=dict(export_doc["provenance"],
                                      settings=dict(export_doc["provenance"]["settings"], lobes=1)))
    out.append(Case("export-analytic", "export: an analytic GGX (alpha 0.3) as an RGL file, in Mitsuba's "
                    "`measured`, against Specula's render of the material", 0.02,
                    {"kind": "library", "id": "file"},
                    lambda: {"type": "measured", "filename": _exported["export-analytic"]},
                    material_file=export_doc,
                    prepare=lambda work, specula: export_file(specula, work, "export-analytic",
                                                              os.path.join(work, "export-analytic.analytic.json"))))
    out.append(Case("export-isf", "export: the default ISF fit of paper_white_rgb as an RGL file, in "
                    "Mitsuba's `measured`, against Specula's render of the fit", 0.02,
                    {"kind": "library", "id": "file"},
                    lambda: {"type": "measured", "filename": _exported["export-isf"]},
                    material_file=lambda work: os.path.join(work, "paper.isf.json"),
                    prepare=lambda work, specula: fit_and_export(specula, work, paper)))
    for stem in ("paper_white_rgb", "cc_ibiza_sunset_rgb"):
        path = os.path.join(data_dir, stem + ".bsdf")
        name = f"export-measured-{stem}"
        out.append(Case(name, f"export: the measured {stem}, re-exported as an RGL file, in Mitsuba's "
                        "`measured`, against Specula's render of the measurement", 0.02,
                        {"kind": "measured", "material_id": "file"},
                        (lambda n: lambda: {"type": "measured", "filename": _exported[n]})(name),
                        measured=path, cutoff=True,
                        prepare=(lambda n, p: lambda work, specula: export_file(specula, work, n, p))(name, path)))
    out.append(Case("furnace-lambert", "furnace: Lambert kd = 0.8 in a white environment, `path`", 0.01,
                    {"kind": "analytic", "model": "lambert", "params": {"kd": "0.8"}},
                    lambda: {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.8}},
                    light="furnace", spp=256))
    ggx_params = {"kd": [0.2, 0.2, 0.2], "ks": [0.8, 0.8, 0.8], "alpha": 0.5, "f0": 0.04}
    out.append(Case("furnace-ggx", "furnace: GGX alpha 0.5 in a white environment, `path`", 0.01,
                    {"kind": "analytic", "model": "ggx",
                     "params": {k: param_string(v) for k, v in ggx_params.items()}},
                    lambda: formula_bsdf("ggx", [ggx_params]), light="furnace", spp=128))
    return out


_exported = {}


def export_file(specula, work, name, source):
    """`specula get SOURCE --format rgl -o WORK/NAME.bsdf`."""
    out = os.path.join(work, name + ".bsdf")
    run = subprocess.run([specula, "get", source, "--format", "rgl", "-o", out],
                         capture_output=True, text=True)
    if run.returncode != 0:
        raise RuntimeError(f"exporting {source} failed:\n{run.stderr}")
    _exported[name] = out


def fit_and_export(specula, work, measurement):
    """The default ISF fit of the measurement (`specula fit`), then its export."""
    fitted = os.path.join(work, "paper.isf.json")
    run = subprocess.run([specula, "fit", measurement, "-o", fitted], capture_output=True, text=True)
    if run.returncode != 0:
        raise RuntimeError(f"fitting {measurement} failed:\n{run.stderr}")
    export_file(specula, work, "export-isf", fitted)


# --- Scenes ---------------------------------------------------------------------------


def specula_scene(case, env_path):
    if case.light == "furnace":
        light = {"kind": "environment", "map": {"kind": "file", "path": env_path},
                 "intensity": 1.0, "samples_per_pixel": case.spp, "visible": False}
    else:
        light = {"kind": "directional", "dir_to_light_world": LIGHT.tolist(),
                 "irradiance_rgb": [1.0, 1.0, 1.0]}
    return {
        "width_px": SIZE * SUPERSAMPLE, "height_px": SIZE * SUPERSAMPLE,
        "camera": {"position": CAMERA, "target": [0, 0, 0], "up": [0, 1, 0],
                   "fov_y_deg": FOV_Y_DEG},
        "lights": [light],
        "objects": [{"geometry": {"kind": "sphere"}, "material": case.specula_material}],
        "background_rgb": [0.0, 0.0, 0.0],
    }


def mitsuba_scene(case):
    if case.light == "furnace":
        emitter = {"type": "constant", "radiance": {"type": "rgb", "value": 1.0}}
        integrator = {"type": "path", "max_depth": 2}
    else:
        emitter = {"type": "directional", "direction": (-LIGHT).tolist(),
                   "irradiance": {"type": "rgb", "value": 1.0}}
        integrator = {"type": "direct"}
    return {
        "type": "scene",
        "integrator": integrator,
        "sensor": {
            "type": "perspective", "fov": FOV_Y_DEG, "fov_axis": "y",
            "to_world": mi.ScalarTransform4f().look_at(origin=CAMERA, target=[0, 0, 0], up=[0, 1, 0]),
            "film": {"type": "hdrfilm", "width": SIZE, "height": SIZE, "rfilter": {"type": "box"}},
            "sampler": {"type": "stratified", "sample_count": case.spp},
        },
        "sphere": {"type": "sphere", "bsdf": case.mitsuba_bsdf()},
        "light": emitter,
    }


def geometry():
    """Per pixel centre: whether the ray hits the unit sphere, and cos of the view and
    light angles there."""
    t = math.tan(math.radians(FOV_Y_DEG) / 2.0)
    j, i = np.mgrid[0:SIZE, 0:SIZE]
    x = (2.0 * (i + 0.5) / SIZE - 1.0) * t
    y = (1.0 - 2.0 * (j + 0.5) / SIZE) * t
    d = np.stack([x, y, -np.ones_like(x)], axis=-1)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    o = np.array(CAMERA)
    b = d @ o
    c = o @ o - 1.0
    disc = b * b - c
    hit = disc > 0
    s = -b - np.sqrt(np.maximum(disc, 0.0))
    p = o + s[..., None] * d
    cos_v = np.einsum("ijk,ijk->ij", p, -d)
    cos_l = p @ LIGHT
    return hit, np.where(hit, cos_v, 0.0), np.where(hit, cos_l, 0.0)


# --- Comparison ---------------------------------------------------------------------


def read_exr(path):
    """Specula's supersampled render, averaged down to SIZE² pixels."""
    img = np.array(mi.Bitmap(path), dtype=np.float64)[..., :3]
    k = SUPERSAMPLE
    return img.reshape(SIZE, k, SIZE, k, 3).mean(axis=(1, 3))


def compare(case, spec, ref):
    hit, cos_v, cos_l = geometry()
    mask = hit & (cos_v > math.cos(math.radians(RIM_DEG)))
    if case.light != "furnace":
        mask &= cos_l > 0.02
    if case.cutoff:
        cut = math.cos(math.radians(CUTOFF_MARGIN_DEG))
        mask &= (cos_v > cut) & (cos_l > cut)
    s, m = spec[mask], ref[mask]
    result = {"pixels": int(mask.sum()), "brightness": float(s.sum() / m.sum())}
    if case.light == "furnace":
        # Rings of equal view angle: the directional albedo at that angle.
        edges = np.linspace(math.cos(math.radians(RIM_DEG)), 1.0, 9)
        rings = []
        for lo, hi in zip(edges[:-1], edges[1:]):
            ring = mask & (cos_v >= lo) & (cos_v < hi)
            rings.append((spec[ring].mean(axis=0), ref[ring].mean(axis=0)))
        diffs = [np.abs(a - b).sum() / b.sum() for a, b in rings]
        result["mean_rel"] = float(np.mean(diffs))
        result["max_ring_rel"] = float(np.max(diffs))
        result["albedo_specula"] = [float(a.mean()) for a, _ in rings]
        result["albedo_mitsuba"] = [float(b.mean()) for _, b in rings]
    else:
        result["mean_rel"] = float(np.abs(s - m).sum() / m.sum())
        per_pixel = np.abs(s - m).sum(axis=-1) / np.maximum(m.sum(axis=-1), 1e-6)
        result["median_pixel_rel"] = float(np.median(per_pixel))
        result["p95_pixel_rel"] = float(np.percentile(per_pixel, 95))
    result["pass"] = {
        "check": result["mean_rel"] <= case.bound,
        "control": result["mean_rel"] > case.bound,
        "info": True,
    }[case.role]
    return result, mask


def write_figure(path, ref, spec, mask):
    """Mitsuba | Specula | |d| (heat, 10x the reference's scale), exposed alike."""
    scale = np.percentile(ref[mask].max(axis=-1), 99) if mask.any() else 1.0
    scale = scale if scale > 0 else 1.0
    diff = np.abs(spec - ref).sum(axis=-1) / (3.0 * scale) * 10.0
    heat = np.stack([np.clip(diff, 0, 1), np.clip(diff - 0.5, 0, 0.5) * 2, np.zeros_like(diff)], axis=-1)
    gap = np.full((SIZE, 4, 3), 0.2)
    panel = np.concatenate([ref / scale, gap, spec / scale, gap, heat], axis=1)
    panel = np.clip(panel, 0.0, 1.0).astype(np.float32)
    mi.Bitmap(panel).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.UInt8, True).write(path)


def run_case(case, specula, out_dir, work):
    env = os.path.join(work, "white.exr")
    if not os.path.exists(env):
        mi.Bitmap(np.ones((8, 16, 3), dtype=np.float32)).write(env)
    scene_path = os.path.join(work, case.name + ".scene.json")
    with open(scene_path, "w") as f:
        json.dump(specula_scene(case, env), f)
    exr = os.path.join(work, case.name + ".exr")
    cmd = [specula, "preview"]
    if callable(case.material_file):
        cmd.append(case.material_file(work))
    elif case.material_file is not None:
        material_path = os.path.join(work, case.name + ".analytic.json")
        with open(material_path, "w") as f:
            json.dump(case.material_file, f)
        cmd.append(material_path)
    if case.prepare is not None:
        case.prepare(work, specula)
    cmd += ["--scene-file", scene_path, "--linear", "-o", exr]
    if case.measured:
        cmd += ["--measurement", case.measured]
    t0 = time.time()
    run = subprocess.run(cmd, capture_output=True, text=True)
    if run.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{run.stderr}")
    t1 = time.time()
    spec = read_exr(exr)
    ref = np.array(mi.render(mi.load_dict(mitsuba_scene(case))), dtype=np.float64)[..., :3]
    t2 = time.time()
    np.save(os.path.join(work, case.name + ".mitsuba.npy"), ref)
    result, mask = compare(case, spec, ref)
    result.update({"case": case.name, "what": case.what, "bound": case.bound, "role": case.role,
                   "specula_s": round(t1 - t0, 2), "mitsuba_s": round(t2 - t1, 2),
                   "specula_renderer": run.stderr.strip().splitlines()[-1] if run.stderr.strip() else ""})
    write_figure(os.path.join(out_dir, case.name + ".png"), ref, spec, mask)
    return result


ROLE_WORDS = {"check": "bound", "control": "control, must be past", "info": "information, bound"}
BOUND_PREFIX = {"check": "", "control": "> ", "info": "("}
BOUND_SUFFIX = {"check": "", "control": "", "info": ")"}
VERDICT = {"check": "pass", "control": "past its bound, as a control must", "info": "information"}


def markdown(results):
    lines = ["| case | what | pixels | mean \\|d\\| | bound | brightness Specula / Mitsuba | result |",
             "|---|---|---:|---:|---:|---:|---|"]
    for r in results:
        lines.append(
            f"| `{r['case']}` | {r['what']} | {r['pixels']} | {100 * r['mean_rel']:.2f} % | "
            f"{BOUND_PREFIX[r['role']]}{100 * r['bound']:.1f} %{BOUND_SUFFIX[r['role']]} | "
            f"{r['brightness']:.4f} | "
            f"{VERDICT[r['role']] if r['pass'] else '**FAIL**'} |")
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--specula", required=True, help="the specula CLI binary")
    ap.add_argument("--data", required=True, help="the folder of the shared RGL files")
    ap.add_argument("--out", required=True, help="where the figures and results go")
    ap.add_argument("--case", action="append", help="run only these cases")
    ap.add_argument("--list", action="store_true")
    args = ap.parse_args()
    all_cases = cases(args.data)
    if args.list:
        for c in all_cases:
            print(f"{c.name}: {c.what} (bound {100 * c.bound:.1f} %)")
        return 0
    chosen = [c for c in all_cases if not args.case or c.name in args.case]
    unknown = set(args.case or []) - {c.name for c in all_cases}
    if unknown:
        print(f"no such case: {sorted(unknown)}", file=sys.stderr)
        return 2
    os.makedirs(args.out, exist_ok=True)
    results = []
    with tempfile.TemporaryDirectory() as work:
        for case in chosen:
            r = run_case(case, args.specula, args.out, work)
            results.append(r)
            print(f"{r['case']:>28}: mean |d| {100 * r['mean_rel']:6.2f} % "
                  f"({ROLE_WORDS[r['role']]} {100 * r['bound']:.1f} %), "
                  f"brightness {r['brightness']:.4f}, {r['pixels']} px  {'ok' if r['pass'] else 'FAIL'}",
                  flush=True)
    with open(os.path.join(args.out, "results.json"), "w") as f:
        json.dump(results, f, indent=1)
    with open(os.path.join(args.out, "results.md"), "w") as f:
        f.write(markdown(results))
    failed = [r["case"] for r in results if not r["pass"]]
    if failed:
        print(f"past their bound against Mitsuba 3: {failed}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
