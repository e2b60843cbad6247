"""bpm-render's OBJ + MTL + camera scenes as Mitsuba 3 scenes, with bpm's material models.

The mapping follows cpp_host/src/scene.cpp (the MTL table of the README) and the models in
src/render/bsdf.rs, emitters.rs and camera.rs:

| bpm material | what bpm computes | Mitsuba 3 |
|---|---|---|
| diffuse `Kd` | Lambert `Kd / pi` on both sides | `twosided` + `diffuse` |
| mirror `Ks` | perfect reflection times `Ks`, no Fresnel, both sides | `twosided` + `conductor` (`material none`: F = 1) with `specular_reflectance Ks` |
| glass `Ni`, `Tf` | smooth Fresnel dielectric, outside index 1, refracted light times `Tf` | `dielectric` (`int_ior Ni`, `ext_ior 1`, `specular_transmittance Tf`) |
| glossy `Ks`, `Pr` | GGX, alpha = `Pr`^2 (at least 1e-3), separable Smith G1 G1, no Fresnel, tint `Ks`, both sides | `twosided` + `roughconductor` (`ggx`, `alpha`, `material none`, `specular_reflectance Ks`): the same formula, Mitsuba's G is G1 G1 too |
| `Ke` | one-sided: radiance `Ke` towards the side the face winds to, `(v1 - v0) x (v2 - v0)` | `area` emitter on a mesh with `face_normals`: Mitsuba emits along its face normal, the same cross product |
| camera | pinhole, vertical fov, right = forward x up, box-filtered jittered pixels | `perspective` with `fov_axis y`, `look_at`, `hdrfilm` with a `box` filter |
| medium | homogeneous, `sigma_a`, `sigma_s` per RGB channel, Henyey-Greenstein `g`; ambient around everything; closed meshes name their interior | `homogeneous` (`sigma_t`, `albedo`, `hg`), the ambient one as every shape's exterior and the camera's medium |

Colours are clamped to [0, 1] as bpm-render does, faces without a material are white
diffuse (0.8), and degenerate faces are dropped. Triangles are not welded: every corner keeps
the normal its face gives it in the OBJ, so the interpolated shading normals are bpm's.
"""
import math
import os
import struct

import numpy as np


def _records(path):
    """The (keyword, arguments) of each line of an OBJ, MTL or camera file, comments and blank
    lines left out."""
    with open(path) as f:
        for raw in f:
            line = raw.split("#", 1)[0].strip()
            if line:
                key, *rest = line.split()
                yield key, rest


def _clamp01(c):
    return [min(max(float(x) if math.isfinite(float(x)) else 0.0, 0.0), 1.0) for x in c]


def parse_mtl(path):
    """Material name -> dict of the MTL keys bpm-render reads."""
    mats, cur = {}, None
    for key, rest in _records(path):
        if key == "newmtl":
            cur = {"name": rest[0], "Kd": [0.0] * 3, "Ks": [0.0] * 3, "Ke": [0.0] * 3,
                   "Tf": [0.0] * 3, "Ni": 1.0, "Ns": 0.0, "Pr": 0.0, "illum": -1,
                   "bpm_interior": ""}
            mats[rest[0]] = cur
        elif cur is None:
            continue
        elif key in ("Kd", "Ks", "Ke", "Tf"):
            vals = [float(x) for x in rest[:3]]
            cur[key] = vals + [vals[-1]] * (3 - len(vals))
        elif key in ("Ni", "Ns", "Pr"):
            cur[key] = float(rest[0])
        elif key == "illum":
            cur["illum"] = int(rest[0])
        elif key == "bpm_interior":
            cur["bpm_interior"] = rest[0]
    return mats


def bpm_material(m):
    """The bpm material that bpm-render makes of an MTL entry (cpp_host/src/scene.cpp)."""
    illum = m["illum"]
    white = [1.0, 1.0, 1.0]
    black = lambda c: max(c) <= 0.0
    out = {"emission": [max(float(e), 0.0) for e in m["Ke"]]}
    if illum in (3, 5):
        out.update(kind="mirror", color=_clamp01(white if black(m["Ks"]) else m["Ks"]))
    elif illum in (4, 6, 7):
        out.update(kind="glass", color=_clamp01(white if black(m["Tf"]) else m["Tf"]),
                   ior=m["Ni"] if m["Ni"] > 0 else 1.5)
    elif m["Pr"] > 0 or (illum == 2 and max(m["Ks"]) > max(m["Kd"])):
        r = m["Pr"] if m["Pr"] > 0 else math.sqrt(2.0 / (max(m["Ns"], 0.0) + 2.0))
        out.update(kind="glossy", color=_clamp01(m["Kd"] if black(m["Ks"]) else m["Ks"]),
                   roughness=min(max(r, 0.0), 1.0))
    else:
        out.update(kind="diffuse", color=_clamp01(m["Kd"]))
    out["interior"] = m.get("bpm_interior", "")
    return out


def parse_obj(path):
    """Triangles per material: {material: (positions (n,3,3), normals (n,3,3) or None)}, and
    the MTL materials. Polygons are fanned from their first corner (planar faces give the same
    surface whatever the diagonal)."""
    verts, norms = [], []
    groups = {}
    mtl = {}
    cur = None
    base = os.path.dirname(os.path.abspath(path))
    for key, rest in _records(path):
        if key == "v":
            verts.append([float(x) for x in rest[:3]])
        elif key == "vn":
            norms.append([float(x) for x in rest[:3]])
        elif key == "mtllib":
            for name in rest:
                p = os.path.join(base, name)
                if os.path.exists(p):
                    mtl.update(parse_mtl(p))
        elif key == "usemtl":
            cur = rest[0] if rest else None
        elif key == "f":
            corners = []
            for c in rest:
                parts = c.split("/")
                vi = int(parts[0])
                vi = vi - 1 if vi > 0 else len(verts) + vi
                ni = -1
                if len(parts) >= 3 and parts[2]:
                    ni = int(parts[2])
                    ni = ni - 1 if ni > 0 else len(norms) + ni
                corners.append((vi, ni))
            g = groups.setdefault(cur if cur in mtl else None, [])
            for k in range(1, len(corners) - 1):
                g.append((corners[0], corners[k], corners[k + 1]))
    verts = np.asarray(verts, dtype=np.float64)
    norms = np.asarray(norms, dtype=np.float64).reshape(-1, 3)
    out = {}
    for name, tris in groups.items():
        vi = np.array([[c[0] for c in t] for t in tris])
        ni = np.array([[c[1] for c in t] for t in tris])
        pos = verts[vi]
        face = np.cross(pos[:, 1] - pos[:, 0], pos[:, 2] - pos[:, 0])
        length = np.linalg.norm(face, axis=1)
        keep = length > 0
        pos, ni, face, length = pos[keep], ni[keep], face[keep], length[keep]
        face = face / length[:, None]
        nrm = np.repeat(face[:, None, :], 3, axis=1)
        smooth = False
        if len(norms):
            have = ni >= 0
            n = norms[np.where(have, ni, 0)]
            nl = np.linalg.norm(n, axis=2)
            ok = have & (nl > 0)
            nrm = np.where(ok[:, :, None], n / np.maximum(nl, 1e-30)[:, :, None], nrm)
            smooth = bool(ok.any())
        if len(pos):
            out[name] = (pos, nrm if smooth else None)
    return out, mtl


def parse_camera(path):
    cam = {"up": [0.0, 1.0, 0.0], "vfov": 60.0, "resolution": (512, 512), "media": {},
           "ambient": ""}
    for key, rest in _records(path):
        if key in ("position", "look_at", "up"):
            cam[key] = [float(x) for x in rest[:3]]
        elif key == "vfov":
            cam["vfov"] = float(rest[0])
        elif key == "resolution":
            cam["resolution"] = (int(rest[0]), int(rest[1]))
        elif key == "medium":
            name = rest[0]
            sa = [float(x) for x in rest[2:5]]
            ss = [float(x) for x in rest[6:9]]
            g = float(rest[10])
            cam["media"][name] = {"sigma_a": sa, "sigma_s": ss, "g": g}
        elif key == "ambient":
            cam["ambient"] = rest[0]
    return cam


def write_ply(path, pos, nrm):
    """Binary little-endian PLY of unwelded triangles (3 vertices each)."""
    n = len(pos)
    v = pos.reshape(-1, 3).astype("<f4")
    cols = [v]
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {3 * n}",
              "property float x", "property float y", "property float z"]
    if nrm is not None:
        cols.append(nrm.reshape(-1, 3).astype("<f4"))
        header += ["property float nx", "property float ny", "property float nz"]
    header += [f"element face {n}", "property list uchar int vertex_indices", "end_header"]
    data = np.concatenate(cols, axis=1).astype("<f4")
    faces = np.zeros(n, dtype=[("c", "u1"), ("i", "<i4", 3)])
    faces["c"] = 3
    faces["i"] = np.arange(3 * n, dtype="<i4").reshape(n, 3)
    with open(path, "wb") as f:
        f.write(("\n".join(header) + "\n").encode())
        f.write(data.tobytes())
        f.write(faces.tobytes())


def _rgb(c):
    return {"type": "rgb", "value": [float(x) for x in c]}


def _bsdf(mat):
    k = mat["kind"]
    if k == "diffuse":
        return {"type": "twosided", "b": {"type": "diffuse", "reflectance": _rgb(mat["color"])}}
    if k == "mirror":
        return {"type": "twosided", "b": {"type": "conductor", "material": "none",
                                          "specular_reflectance": _rgb(mat["color"])}}
    if k == "glass":
        return {"type": "dielectric", "int_ior": float(mat["ior"]), "ext_ior": 1.0,
                "specular_transmittance": _rgb(mat["color"])}
    if k == "glossy":
        alpha = min(max(mat["roughness"] ** 2, 1e-3), 1.0)
        return {"type": "twosided", "b": {"type": "roughconductor", "distribution": "ggx",
                                          "alpha": alpha, "material": "none",
                                          "specular_reflectance": _rgb(mat["color"])}}
    raise ValueError(k)


def scene_dict(obj_path, camera_path, width, height, cache_dir, integrator):
    """A dict for mi.load_dict. `integrator` is a dict (type, max_depth, ...); media turn a
    `path` integrator into `volpath`. Writes one PLY per material into cache_dir."""
    os.makedirs(cache_dir, exist_ok=True)
    groups, mtl = parse_obj(obj_path)
    cam = parse_camera(camera_path)
    w, h = width or cam["resolution"][0], height or cam["resolution"][1]
    d = {"type": "scene"}
    media = cam["media"]
    for name, m in media.items():
        st = [a + s for a, s in zip(m["sigma_a"], m["sigma_s"])]
        alb = [s / t if t > 0 else 0.0 for s, t in zip(m["sigma_s"], st)]
        d["medium_" + name] = {"type": "homogeneous", "sigma_t": _rgb(st), "albedo": _rgb(alb),
                               "phase": {"type": "hg", "g": float(m["g"])}, "scale": 1.0}
    ambient = cam["ambient"] if cam["ambient"] in media else ""
    integ = dict(integrator)
    if media and integ.get("type") == "path":
        integ["type"] = "volpath"
    d["integrator"] = integ
    sensor = {
        "type": "perspective", "fov_axis": "y", "fov": float(cam["vfov"]),
        "near_clip": 1e-3, "far_clip": 1e7,
        "to_world": _look_at(cam["position"], cam["look_at"], cam["up"]),
        "film": {"type": "hdrfilm", "width": int(w), "height": int(h), "pixel_format": "rgb",
                 "rfilter": {"type": "box"}, "sample_border": False},
        "sampler": {"type": "independent"},
    }
    if ambient:
        sensor["medium"] = {"type": "ref", "id": "medium_" + ambient}
    d["sensor"] = sensor
    for k, (name, (pos, nrm)) in enumerate(sorted(groups.items(), key=lambda x: str(x[0]))):
        if name is None:
            mat = {"kind": "diffuse", "color": [0.8] * 3, "emission": [0.0] * 3, "interior": ""}
        else:
            mat = bpm_material(mtl[name])
        emissive = max(mat["emission"]) > 0
        ply = os.path.join(cache_dir, f"shape{k}.ply")
        # Emitters take bpm's winding normal; bpm's emitters ignore vertex normals.
        write_ply(ply, pos, None if emissive else nrm)
        shape = {"type": "ply", "filename": ply, "face_normals": nrm is None or emissive,
                 "bsdf": _bsdf(mat)}
        if emissive:
            shape["emitter"] = {"type": "area", "radiance": _rgb(mat["emission"])}
        if media:
            inside = mat["interior"] if mat["interior"] else ambient
            if ambient:
                shape["exterior"] = {"type": "ref", "id": "medium_" + ambient}
            if inside and inside != "vacuum" and inside in media:
                shape["interior"] = {"type": "ref", "id": "medium_" + inside}
        d[f"shape{k}_{name or 'default'}"] = shape
    return d


def _look_at(origin, target, up):
    import mitsuba as mi
    return mi.ScalarTransform4f().look_at(origin=origin, target=target, up=up)


def read_pfm(path):
    """A PFM file as (H, W, 3) float32, top row first."""
    with open(path, "rb") as f:
        magic = f.readline().strip()
        w, h = (int(x) for x in f.readline().split())
        scale = float(f.readline())
        data = np.frombuffer(f.read(), dtype="<f4" if scale < 0 else ">f4")
    ch = 3 if magic == b"PF" else 1
    img = data[: w * h * ch].reshape(h, w, ch)[::-1]
    return np.ascontiguousarray(img.astype(np.float32))


def write_pfm(path, img):
    img = np.asarray(img, dtype="<f4")
    h, w = img.shape[:2]
    with open(path, "wb") as f:
        f.write(f"PF\n{w} {h}\n-1.0\n".encode())
        f.write(np.ascontiguousarray(img[::-1]).tobytes())
