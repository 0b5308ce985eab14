"""Specula's MaterialX, glTF and USD exports, checked by the formats' own tools.

Every demo material of a fresh server (fetched as a new user would, with
`specula get ID --format F -o OUT`), every demo highlight (`GET
/v1/highlights/{id}/export/F`) and every shared real measurement (`specula get FILE
--format F`, approximated on this machine) is exported as MaterialX with
open_pbr_surface and with standard_surface, glTF 2.0 binary and USD text, then:

- MaterialX (PyPI `materialx`): the document loads, `validate()` passes with the
  standard data libraries imported, and the GLSL shader generator generates a pixel
  shader for its material;
- glTF (npm `gltf-validator`, the Khronos validator): 0 errors and 0 warnings;
- USD (PyPI `usd-core`): the stage opens, the sphere's bound material is the export's,
  its universal surface is a UsdPreviewSurface and its `mtlx` surface the OpenPBR node,
  and every UsdValidation validator passes. usd-core ships no usdMtlx plugin, so its
  shader registry does not know MaterialX's node definitions: the one error that says
  so (MissingShaderIdInRegistry for an `ND_` shader) is checked instead against
  MaterialX's own definition of that node (each input's name and type).

Writes OUT/exports.json and OUT/exports.md (each export's size and time, each
approximation's Elog beside the material's own) and exits 1 on any failure.

Usage: exports_check.py --bin target/debug --data ../shared/data --node-modules DIR --out DIR
"""

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request

import MaterialX as mx
import MaterialX.PyMaterialXGenGlsl as mx_glsl
import MaterialX.PyMaterialXGenShader as mx_gen
from pxr import Sdf, Usd, UsdShade, UsdValidation

FORMATS = [
    ("mtlx", "mtlx"),
    ("mtlx-standard", "mtlx"),
    ("gltf", "glb"),
    ("usd", "usda"),
]

VALIDATE_GLB_JS = """
const validator = require('gltf-validator');
const fs = require('fs');
validator.validateBytes(new Uint8Array(fs.readFileSync(process.argv[2])))
  .then(r => console.log(JSON.stringify(r.issues)))
  .catch(e => { console.error(String(e)); process.exit(2); });
"""


def standard_libraries():
    lib = mx.createDocument()
    mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.getDefaultDataSearchPath(), lib)
    return lib


STDLIB = standard_libraries()


def check_mtlx(path):
    doc = mx.createDocument()
    mx.readFromXmlFile(doc, path)
    doc.setDataLibrary(STDLIB)
    ok, message = doc.validate()
    if not ok:
        return f"validate(): {message.strip()}"
    materials = [m for m in doc.getMaterialNodes()]
    if len(materials) != 1:
        return f"expected one material, found {len(materials)}"
    shaders = mx.getShaderNodes(materials[0])
    if len(shaders) != 1 or shaders[0].getNodeDef() is None:
        return "the material's surface shader has no node definition in the standard libraries"
    # Every input the export sets is one the node definition declares, with its type.
    nodedef = shaders[0].getNodeDef()
    for i in shaders[0].getInputs():
        declared = nodedef.getActiveInput(i.getName())
        if declared is None or declared.getType() != i.getType():
            return f"input {i.getName()} ({i.getType()}) is not declared by {nodedef.getName()}"
    generator = mx_glsl.GlslShaderGenerator.create()
    context = mx_gen.GenContext(generator)
    context.registerSourceCodeSearchPath(mx.getDefaultDataSearchPath())
    shader = generator.generate(materials[0].getName(), materials[0], context)
    pixel = shader.getSourceCode(mx_gen.PIXEL_STAGE)
    if len(pixel) < 1000:
        return "the GLSL generator made no pixel shader"
    return None


def check_glb(path, node_modules):
    with tempfile.NamedTemporaryFile("w", suffix=".js", dir=node_modules, delete=False) as f:
        f.write(VALIDATE_GLB_JS)
        script = f.name
    try:
        out = subprocess.run(["node", script, path], capture_output=True, text=True, check=False)
    finally:
        os.unlink(script)
    if out.returncode != 0:
        return f"gltf-validator failed: {out.stderr.strip()}"
    issues = json.loads(out.stdout)
    if issues["numErrors"] or issues["numWarnings"]:
        return "gltf-validator: " + "; ".join(
            f"{m['code']} {m.get('pointer', '')}: {m['message']}" for m in issues["messages"]
        )
    return None


def mtlx_declares(node_id, shader):
    """The inputs of a USD shader of MaterialX node `node_id`, against MaterialX's definition."""
    nodedef = STDLIB.getNodeDef(node_id)
    if nodedef is None:
        return f"MaterialX has no node definition {node_id}"
    usd_types = {"float": Sdf.ValueTypeNames.Float, "color3": Sdf.ValueTypeNames.Color3f}
    for i in shader.GetInputs():
        declared = nodedef.getActiveInput(i.GetBaseName())
        if declared is None:
            return f"{node_id} declares no input {i.GetBaseName()}"
        if usd_types.get(declared.getType()) != i.GetTypeName():
            return f"{node_id}.{i.GetBaseName()} is {declared.getType()} in MaterialX, {i.GetTypeName()} here"
    return None


def check_usd(path):
    stage = Usd.Stage.Open(path)
    if not stage:
        return "the stage does not open"
    ball = stage.GetPrimAtPath("/Root/Ball")
    material, _ = UsdShade.MaterialBindingAPI(ball).ComputeBoundMaterial()
    if not material:
        return "no material is bound to /Root/Ball"
    universal = material.ComputeSurfaceSource()[0]
    if not universal or universal.GetShaderId() != "UsdPreviewSurface":
        return "the universal surface is not a UsdPreviewSurface"
    mtlx_surface = material.ComputeSurfaceSource("mtlx")[0]
    if not mtlx_surface or mtlx_surface.GetShaderId() != "ND_open_pbr_surface_surfaceshader":
        return "the mtlx render context is not the OpenPBR surface"
    registry = UsdValidation.ValidationRegistry()
    context = UsdValidation.ValidationContext(registry.GetOrLoadAllValidators())
    problems = []
    for e in context.Validate(stage):
        if e.GetType() == UsdValidation.ValidationErrorType.Info:
            continue
        sites = [
            s.GetPrim() if s.IsPrim() else s.GetProperty().GetPrim()
            for s in e.GetSites()
            if s.IsPrim() or s.IsProperty()
        ]
        if e.GetName() == "MissingShaderIdInRegistry" and sites and all(
            UsdShade.Shader(p).GetShaderId().startswith("ND_") for p in sites
        ):
            for p in sites:
                shader = UsdShade.Shader(p)
                wrong = mtlx_declares(shader.GetShaderId(), shader)
                if wrong:
                    problems.append(wrong)
            continue
        problems.append(f"{e.GetName()}: {e.GetMessage()}")
    return "; ".join(problems) or None


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def demo_materials(url, deadline_s=300):
    """The demo library's materials once every demo fit has finished."""
    start = time.time()
    while time.time() - start < deadline_s:
        try:
            with urllib.request.urlopen(f"{url}/v1/materials?tag=demo", timeout=5) as r:
                body = json.load(r)
            items = body if isinstance(body, list) else body.get("materials", body.get("items", []))
            with urllib.request.urlopen(f"{url}/v1/jobs", timeout=5) as r:
                jobs = json.load(r)
            jobs = jobs if isinstance(jobs, list) else jobs.get("jobs", [])
            busy = [j for j in jobs if j.get("state") in ("queued", "running")]
            if len(items) >= 4 and not busy:
                return items
        except OSError:
            pass
        time.sleep(0.5)
    raise SystemExit("the demo library was not fitted in time")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True, help="the directory of specula and specula-server")
    ap.add_argument("--data", required=True)
    ap.add_argument("--node-modules", required=True, help="a directory holding node_modules/gltf-validator")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    specula = os.path.join(args.bin, "specula")
    work = tempfile.mkdtemp(prefix="specula-exports-")
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    log = open(os.path.join(work, "server.log"), "w")
    server = subprocess.Popen(
        [os.path.join(args.bin, "specula-server"), "--bind", f"127.0.0.1:{port}", "--data-dir", os.path.join(work, "data")],
        stdout=log, stderr=subprocess.STDOUT,
    )
    results, failures = [], []
    try:
        subjects = []
        for m in demo_materials(url):
            subjects.append((m["name"], ["--server", url, "get", m["id"]], m.get("elog")))
        # The demo highlights, through the API (the CLI's `get` takes materials).
        with urllib.request.urlopen(f"{url}/v1/highlights", timeout=5) as r:
            highlights = json.load(r)
        highlights = highlights if isinstance(highlights, list) else highlights.get("highlights", [])
        for h in [h for h in highlights if "demo" in h.get("tags", [])]:
            subjects.append((h["name"], ("http", f"{url}/v1/highlights/{h['id']}"), None))
        for f in sorted(os.listdir(args.data)):
            if f.endswith((".brdf", ".bsdf", ".binary", ".astm", ".txt")):
                subjects.append((f, ["get", os.path.join(args.data, f)], None))
        for name, get, _ in subjects:
            row = {"material": name, "files": {}}
            t0 = time.time()
            if get[0] == "http":
                with urllib.request.urlopen(f"{get[1]}/interchange", timeout=60) as r:
                    row["approximation"] = json.load(r)
            else:
                approx = subprocess.run([specula, *get, "--format", "openpbr"], capture_output=True, text=True, check=False)
                if approx.returncode != 0:
                    failures.append(f"{name}: get --format openpbr: {approx.stderr.strip()}")
                    continue
                row["approximation"] = json.loads(approx.stdout)
            row["approximation_s"] = round(time.time() - t0, 3)
            for fmt, ext in FORMATS:
                out = os.path.join(work, f"{name.replace('/', '_')}.{fmt}.{ext}")
                t0 = time.time()
                if get[0] == "http":
                    fmt_path, query = ("mtlx", "?shader=standard_surface") if fmt == "mtlx-standard" else (fmt, "")
                    with urllib.request.urlopen(f"{get[1]}/export/{fmt_path}{query}", timeout=60) as r:
                        with open(out, "wb") as f:
                            f.write(r.read())
                else:
                    got = subprocess.run([specula, *get, "--format", fmt, "-o", out], capture_output=True, text=True, check=False)
                    if got.returncode != 0:
                        failures.append(f"{name} {fmt}: {got.stderr.strip()}")
                        continue
                seconds = time.time() - t0
                check = {"mtlx": check_mtlx, "usda": check_usd}.get(ext)
                problem = check(out) if check else check_glb(out, args.node_modules)
                row["files"][fmt] = {"bytes": os.path.getsize(out), "seconds": round(seconds, 3), "ok": problem is None}
                if problem:
                    failures.append(f"{name} {fmt}: {problem}")
                    print(f"FAIL {name} {fmt}: {problem}")
                else:
                    print(f"ok   {name} {fmt} ({os.path.getsize(out)} bytes, {seconds:.2f} s)")
            results.append(row)
    finally:
        server.terminate()
        server.wait(timeout=30)
        log.close()
    with open(os.path.join(args.out, "exports.json"), "w") as f:
        json.dump(results, f, indent=1)
    lines = [
        "| material | mapping | Elog, material | Elog, OpenPBR | OpenPBR against the material | fit (s) | .mtlx | .glb | .usda |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    fmt_e = lambda x: "-" if x is None else (f"{x:.4f}" if x >= 1e-3 else f"{x:.2e}")
    for r in results:
        a = r["approximation"]
        size = lambda k: f"{r['files'][k]['bytes']:,} B" if k in r["files"] else "-"
        lines.append(
            f"| {r['material']} | {a['mapping']} | {fmt_e(a.get('material_elog'))} | {fmt_e(a.get('elog'))} "
            f"| {fmt_e(a['elog_to_material'])} | {a['fit_ms'] / 1e3:.2f} | {size('mtlx')} | {size('gltf')} | {size('usd')} |"
        )
    with open(os.path.join(args.out, "exports.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))
    if failures:
        print(f"\n{len(failures)} export check(s) failed:", file=sys.stderr)
        for f in failures:
            print("  " + f, file=sys.stderr)
        sys.exit(1)
    print(f"\nevery export of {len(results)} materials passes its tools' checks")


if __name__ == "__main__":
    main()
