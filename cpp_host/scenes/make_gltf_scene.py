#!/usr/bin/env python3
"""Writes the textured glTF 2.0 demo scene for bpm-render: cpp_host/scenes/textured_room.gltf,
its buffer (textured_room.bin) and its two textures (checker.png, tiles.png). Python 3 only,
no packages. Run it to regenerate them:

    python3 cpp_host/scenes/make_gltf_scene.py [OUT_DIR]

A room 4 m wide with a checkered floor, a tiled back wall, a red and a green side wall, a
white ceiling with an emissive panel (KHR_materials_emissive_strength), a textured crate
turned by its node's rotation, a rough gold sphere (metallic), a glass sphere
(KHR_materials_transmission + KHR_materials_ior), a small point light (KHR_lights_punctual)
and the camera, inside the room by the front wall, as a node with a translation and a rotation.
"""
import base64
import json
import math
import os
import struct
import sys
import zlib


def png(width, height, pixel):
    """An 8-bit RGB PNG of pixel(x, y) -> (r, g, b), row 0 at the top."""
    raw = bytearray()
    for y in range(height):
        raw.append(0)
        for x in range(width):
            raw.extend(pixel(x, y))

    def chunk(kind, data):
        c = struct.pack(">I", len(data)) + kind + data
        return c + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(bytes(raw), 9)) + chunk(b"IEND", b""))


def checker(x, y):
    return (225, 220, 205) if ((x // 16) + (y // 16)) % 2 == 0 else (40, 45, 60)


def tiles(x, y):
    # Terracotta tiles with light grout, 4 x 4 tiles on the image.
    if x % 32 < 2 or y % 32 < 2:
        return (215, 210, 200)
    shade = ((x // 32) * 37 + (y // 32) * 61) % 40
    return (170 + shade // 2, 85 + shade // 3, 55)


class Builder:
    def __init__(self):
        self.bin = bytearray()
        self.views, self.accessors, self.meshes, self.nodes = [], [], [], []

    def _accessor(self, data, fmt, count, ctype, atype, target, minmax=None):
        while len(self.bin) % 4:
            self.bin.append(0)
        offset = len(self.bin)
        self.bin.extend(struct.pack("<" + fmt * (len(data)), *data))
        self.views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(self.bin) - offset,
                           "target": target})
        acc = {"bufferView": len(self.views) - 1, "componentType": ctype, "count": count, "type": atype}
        if minmax:
            acc["min"], acc["max"] = minmax
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def mesh(self, name, positions, normals, uvs, indices, material):
        flat = [c for p in positions for c in p]
        lo = [min(p[k] for p in positions) for k in range(3)]
        hi = [max(p[k] for p in positions) for k in range(3)]
        attrs = {
            "POSITION": self._accessor(flat, "f", len(positions), 5126, "VEC3", 34962, (lo, hi)),
            "NORMAL": self._accessor([c for n in normals for c in n], "f", len(normals), 5126, "VEC3", 34962),
            "TEXCOORD_0": self._accessor([c for t in uvs for c in t], "f", len(uvs), 5126, "VEC2", 34962),
        }
        ind = self._accessor(indices, "I", len(indices), 5125, "SCALAR", 34963)
        self.meshes.append({"name": name, "primitives": [{"attributes": attrs, "indices": ind,
                                                          "material": material}]})
        return len(self.meshes) - 1

    def node(self, **kw):
        self.nodes.append(kw)
        return len(self.nodes) - 1


def quad(corner, u_edge, v_edge, uv_scale=(1.0, 1.0)):
    """Quad corner, corner + u, corner + u + v, corner + v, facing u x v."""
    c = corner
    p = [c, [c[k] + u_edge[k] for k in range(3)], [c[k] + u_edge[k] + v_edge[k] for k in range(3)],
         [c[k] + v_edge[k] for k in range(3)]]
    n = [u_edge[1] * v_edge[2] - u_edge[2] * v_edge[1], u_edge[2] * v_edge[0] - u_edge[0] * v_edge[2],
         u_edge[0] * v_edge[1] - u_edge[1] * v_edge[0]]
    ln = math.sqrt(sum(x * x for x in n))
    n = [x / ln for x in n]
    su, sv = uv_scale
    # glTF texture coordinates: (0, 0) is the image's top-left corner.
    uv = [[0, sv], [su, sv], [su, 0], [0, 0]]
    return p, [n] * 4, uv, [0, 1, 2, 0, 2, 3]


def cube(h):
    """An axis-aligned cube of half-size h about the origin, each face with the whole texture."""
    P, N, T, I = [], [], [], []
    faces = [([-h, -h, h], [2 * h, 0, 0], [0, 2 * h, 0]), ([h, -h, -h], [-2 * h, 0, 0], [0, 2 * h, 0]),
             ([h, -h, h], [0, 0, -2 * h], [0, 2 * h, 0]), ([-h, -h, -h], [0, 0, 2 * h], [0, 2 * h, 0]),
             ([-h, h, h], [2 * h, 0, 0], [0, 0, -2 * h]), ([-h, -h, -h], [2 * h, 0, 0], [0, 0, 2 * h])]
    for c, u, v in faces:
        p, n, t, i = quad(c, u, v)
        base = len(P)
        P += p
        N += n
        T += t
        I += [base + k for k in i]
    return P, N, T, I


def sphere(r, rings=24, segments=48):
    P, N, T, I = [], [], [], []
    for i in range(rings + 1):
        th = math.pi * i / rings
        for j in range(segments + 1):
            ph = 2 * math.pi * j / segments
            n = [math.sin(th) * math.cos(ph), math.cos(th), math.sin(th) * math.sin(ph)]
            P.append([r * x for x in n])
            N.append(n)
            T.append([j / segments, i / rings])
    for i in range(rings):
        for j in range(segments):
            a, b = i * (segments + 1) + j, (i + 1) * (segments + 1) + j
            if i > 0:
                I += [a, a + 1, b]
            if i < rings - 1:
                I += [a + 1, b + 1, b]
    return P, N, T, I


def quat_look(eye, target):
    """The rotation that turns glTF's camera (looking down -z, y up) to look from eye at target."""
    f = [target[k] - eye[k] for k in range(3)]
    ln = math.sqrt(sum(x * x for x in f))
    f = [x / ln for x in f]
    z = [-x for x in f]
    x = [z[2], 0.0, -z[0]]  # up (0, 1, 0) x z
    lx = math.sqrt(sum(c * c for c in x))
    x = [c / lx for c in x]
    y = [z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]]
    m = [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]]
    tr = m[0][0] + m[1][1] + m[2][2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        return [(m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s, 0.25 * s]
    s = math.sqrt(1.0 + m[0][0] - m[1][1] - m[2][2]) * 2
    return [0.25 * s, (m[0][1] + m[1][0]) / s, (m[0][2] + m[2][0]) / s, (m[2][1] - m[1][2]) / s]


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))
    b = Builder()
    materials = [
        {"name": "checker_floor", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0},
                                                           "metallicFactor": 0.0, "roughnessFactor": 0.9}},
        {"name": "tiled_wall", "pbrMetallicRoughness": {"baseColorTexture": {"index": 1},
                                                        "metallicFactor": 0.0, "roughnessFactor": 0.8}},
        {"name": "white", "pbrMetallicRoughness": {"baseColorFactor": [0.75, 0.75, 0.72, 1],
                                                   "metallicFactor": 0.0}},
        {"name": "red", "pbrMetallicRoughness": {"baseColorFactor": [0.65, 0.08, 0.06, 1],
                                                 "metallicFactor": 0.0}},
        {"name": "green", "pbrMetallicRoughness": {"baseColorFactor": [0.12, 0.45, 0.12, 1],
                                                   "metallicFactor": 0.0}},
        {"name": "gold", "pbrMetallicRoughness": {"baseColorFactor": [0.95, 0.7, 0.3, 1],
                                                  "metallicFactor": 1.0, "roughnessFactor": 0.4}},
        {"name": "glass", "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], "metallicFactor": 0.0,
                                                   "roughnessFactor": 0.0},
         "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0},
                        "KHR_materials_ior": {"ior": 1.5}}},
        {"name": "crate", "pbrMetallicRoughness": {"baseColorTexture": {"index": 1},
                                                   "baseColorFactor": [0.9, 0.9, 1.0, 1],
                                                   "metallicFactor": 0.0}},
        {"name": "panel_light", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1],
                                                         "metallicFactor": 0.0},
         "emissiveFactor": [1.0, 0.85, 0.6],
         "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 12.0}}},
    ]
    W, H, D = 4.0, 3.0, 4.0  # x in [-2, 2], y in [0, 3], z in [-2, 2]
    root = []
    for name, (c, u, v), mat, uvs in [
        ("floor", ([-2, 0, 2], [4, 0, 0], [0, 0, -4]), 0, (4, 4)),
        ("back_wall", ([-2, 0, -2], [4, 0, 0], [0, 3, 0]), 1, (2, 1.5)),
        ("ceiling", ([-2, 3, -2], [4, 0, 0], [0, 0, 4]), 2, (1, 1)),
        ("left_wall", ([-2, 0, 2], [0, 0, -4], [0, 3, 0]), 3, (1, 1)),
        ("right_wall", ([2, 0, -2], [0, 0, 4], [0, 3, 0]), 4, (1, 1)),
        ("front_wall", ([2, 0, 2], [-4, 0, 0], [0, 3, 0]), 2, (1, 1)),
        ("light_panel", ([-0.5, 2.99, -0.5], [1, 0, 0], [0, 0, 1]), 8, (1, 1)),
    ]:
        p, n, t, i = quad(c, u, v, uvs)
        root.append(b.node(name=name, mesh=b.mesh(name, p, n, t, i, mat)))
    crate = b.mesh("crate", *cube(0.4), 7)
    root.append(b.node(name="crate", mesh=crate, translation=[-0.9, 0.4, -0.6],
                       rotation=[0.0, math.sin(math.radians(25) / 2), 0.0, math.cos(math.radians(25) / 2)]))
    ball = sphere(0.45)
    root.append(b.node(name="gold_ball", mesh=b.mesh("gold_ball", *ball, 5), translation=[0.9, 0.45, -0.8]))
    root.append(b.node(name="glass_ball", mesh=b.mesh("glass_ball", *ball, 6), translation=[0.15, 0.32, -0.05],
                       scale=[0.7, 0.7, 0.7]))
    root.append(b.node(name="bulb", translation=[1.4, 2.2, 1.2],
                       extensions={"KHR_lights_punctual": {"light": 0}}))
    eye, target = [0.0, 1.45, 1.95], [0.0, 0.95, -1.0]
    root.append(b.node(name="camera", camera=0, translation=eye, rotation=quat_look(eye, target)))

    gltf = {
        "asset": {"version": "2.0", "generator": "bpm make_gltf_scene.py"},
        "extensionsUsed": ["KHR_materials_emissive_strength", "KHR_materials_transmission",
                           "KHR_materials_ior", "KHR_lights_punctual"],
        "scene": 0,
        "scenes": [{"nodes": root}],
        "nodes": b.nodes,
        "meshes": b.meshes,
        "materials": materials,
        "textures": [{"source": 0, "sampler": 0}, {"source": 1, "sampler": 0}],
        "samplers": [{"magFilter": 9729, "minFilter": 9729, "wrapS": 10497, "wrapT": 10497}],
        "images": [{"uri": "checker.png"}, {"uri": "tiles.png"}],
        "cameras": [{"type": "perspective",
                     "perspective": {"yfov": math.radians(60.0), "aspectRatio": 1.25, "znear": 0.05}}],
        "extensions": {"KHR_lights_punctual": {"lights": [
            {"type": "point", "color": [1.0, 0.9, 0.8], "intensity": 2.0}]}},
        "buffers": [{"uri": "textured_room.bin", "byteLength": len(b.bin)}],
        "bufferViews": b.views,
        "accessors": b.accessors,
    }
    with open(os.path.join(out, "textured_room.bin"), "wb") as f:
        f.write(b.bin)
    with open(os.path.join(out, "textured_room.gltf"), "w") as f:
        json.dump(gltf, f, indent=1)
        f.write("\n")
    with open(os.path.join(out, "checker.png"), "wb") as f:
        f.write(png(128, 128, checker))
    with open(os.path.join(out, "tiles.png"), "wb") as f:
        f.write(png(128, 128, tiles))
    print(f"textured_room.gltf: {len(b.meshes)} meshes, {len(b.bin)} bytes of buffer")


if __name__ == "__main__":
    main()
