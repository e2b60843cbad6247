#!/usr/bin/env python3
"""Writes the Room, Light Guide, fog and caustic scenes (OBJ + MTL + camera) next to this script.

    python3 cpp_host/scenes/make_scenes.py

The output is deterministic (a fixed seed), so the committed files are what this script writes.
Room: a furnished interior, 5 x 2.8 x 6 m, lit by an uplight inside a closed-bottom shade
(its light reaches the room off the ceiling) and a window patch; most visible light has
bounced at least once. Light Guide: a clear acrylic plate (IOR 1.49), 20 x 15 x 0.6 cm, lit at
one edge by an LED strip inside a housing, with diffuse extraction dots just inside its lower
face, a white reflector under it, seen from above at an angle. Caustic glass: a small light
above a glass ball that focuses it onto a diffuse floor.
"""
import math
import os
import random

HERE = os.path.dirname(os.path.abspath(__file__))


class Obj:
    def __init__(self):
        self.v, self.vn, self.lines = [], [], []
        self.v_index, self.vn_index = {}, {}  # shared vertices keep the files small
        self.current = None
        self.triangles = 0

    def use(self, material):
        if material != self.current:
            self.lines.append(f"usemtl {material}")
            self.current = material

    def vertex(self, p):
        key = "%.5g %.5g %.5g" % p
        if key not in self.v_index:
            self.v.append(key)
            self.v_index[key] = len(self.v)
        return self.v_index[key]

    def normal(self, n):
        key = "%.4f %.4f %.4f" % n
        if key not in self.vn_index:
            self.vn.append(key)
            self.vn_index[key] = len(self.vn)
        return self.vn_index[key]

    def face(self, material, *points):
        """A flat polygon, wound as given (its normal follows the right-hand rule)."""
        self.use(material)
        ids = [self.vertex(p) for p in points]
        self.lines.append("f " + " ".join(str(i) for i in ids))
        self.triangles += len(points) - 2

    def smooth_face(self, material, points, normals):
        self.use(material)
        ids = [(self.vertex(p), self.normal(n)) for p, n in zip(points, normals)]
        self.lines.append("f " + " ".join(f"{v}//{n}" for v, n in ids))
        self.triangles += len(points) - 2

    def box(self, material, lo, hi):
        """An axis-aligned box, faces wound outwards."""
        (x0, y0, z0), (x1, y1, z1) = lo, hi
        self.face(material, (x0, y0, z0), (x1, y0, z0), (x1, y0, z1), (x0, y0, z1))  # -y
        self.face(material, (x0, y1, z0), (x0, y1, z1), (x1, y1, z1), (x1, y1, z0))  # +y
        self.face(material, (x0, y0, z0), (x0, y1, z0), (x1, y1, z0), (x1, y0, z0))  # -z
        self.face(material, (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1))  # +z
        self.face(material, (x0, y0, z0), (x0, y0, z1), (x0, y1, z1), (x0, y1, z0))  # -x
        self.face(material, (x1, y0, z0), (x1, y1, z0), (x1, y1, z1), (x1, y0, z1))  # +x

    def cylinder(self, material, base, radius, height, segments, caps=True):
        """A vertical cylinder with smooth sides, wound outwards."""
        bx, by, bz = base
        ring = [(math.cos(2 * math.pi * k / segments), math.sin(2 * math.pi * k / segments)) for k in range(segments)]
        for k in range(segments):
            (c0, s0), (c1, s1) = ring[k], ring[(k + 1) % segments]
            pts = [(bx + radius * c0, by, bz + radius * s0), (bx + radius * c0, by + height, bz + radius * s0),
                   (bx + radius * c1, by + height, bz + radius * s1), (bx + radius * c1, by, bz + radius * s1)]
            nrm = [(c0, 0, s0), (c0, 0, s0), (c1, 0, s1), (c1, 0, s1)]
            self.smooth_face(material, pts, nrm)
        if caps:
            top = [(bx + radius * c, by + height, bz + radius * s) for c, s in ring]
            bottom = [(bx + radius * c, by, bz + radius * s) for c, s in reversed(ring)]
            self.fan(material, (bx, by + height, bz), top)
            self.fan(material, (bx, by, bz), bottom)

    def fan(self, material, center, ring):
        for k in range(len(ring)):
            self.face(material, center, ring[(k + 1) % len(ring)], ring[k])

    def disk(self, material, center, radius, segments, up):
        """A horizontal disk facing +y (up=True) or -y."""
        cx, cy, cz = center
        ring = [(cx + radius * math.cos(2 * math.pi * k / segments), cy, cz + radius * math.sin(2 * math.pi * k / segments))
                for k in range(segments)]
        for k in range(segments):
            a, b = ring[k], ring[(k + 1) % segments]
            if up:
                self.face(material, center, b, a)
            else:
                self.face(material, center, a, b)

    def sphere(self, material, center, radius, nu, nv):
        """A UV sphere with vertex normals, wound outwards."""
        cx, cy, cz = center

        def at(i, j):
            theta, phi = math.pi * j / nv, 2 * math.pi * i / nu
            n = (math.sin(theta) * math.cos(phi), math.cos(theta), math.sin(theta) * math.sin(phi))
            return (cx + radius * n[0], cy + radius * n[1], cz + radius * n[2]), n

        for j in range(nv):
            for i in range(nu):
                quad = [at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)]
                if j == 0:
                    quad = [quad[0], quad[2], quad[3]]
                elif j == nv - 1:
                    quad = [quad[0], quad[1], quad[2]]
                # j runs down from the pole and i east: this order winds outwards.
                self.smooth_face(material, [p for p, _ in quad], [n for _, n in quad])

    def torus(self, material, center, major, minor, nu, nv):
        cx, cy, cz = center

        def at(i, j):
            u, v = 2 * math.pi * i / nu, 2 * math.pi * j / nv
            n = (math.cos(v) * math.cos(u), math.sin(v), math.cos(v) * math.sin(u))
            p = (cx + (major + minor * math.cos(v)) * math.cos(u), cy + minor * math.sin(v),
                 cz + (major + minor * math.cos(v)) * math.sin(u))
            return p, n

        for i in range(nu):
            for j in range(nv):
                quad = [at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i + 1, j)]
                self.smooth_face(material, [p for p, _ in quad], [n for _, n in quad])

    def write(self, name, header, mtl):
        with open(os.path.join(HERE, name + ".mtl"), "w") as f:
            f.write(mtl)
        with open(os.path.join(HERE, name + ".obj"), "w") as f:
            f.write(header)
            f.write(f"mtllib {name}.mtl\n")
            for p in self.v:
                f.write("v " + p + "\n")
            for n in self.vn:
                f.write("vn " + n + "\n")
            f.write("\n".join(self.lines) + "\n")
        print(f"{name}.obj: {len(self.v)} vertices, {self.triangles} triangles")


def room():
    o = Obj()
    W, H, D = 5.0, 2.8, 6.0
    # Shell: floor, ceiling, four walls (two-sided diffuse; wound towards the inside).
    o.face("floor", (0, 0, 0), (0, 0, D), (W, 0, D), (W, 0, 0))
    o.face("ceiling", (0, H, 0), (W, H, 0), (W, H, D), (0, H, D))
    o.face("wall", (0, 0, D), (0, H, D), (W, H, D), (W, 0, D))
    o.face("wall", (0, 0, 0), (W, 0, 0), (W, H, 0), (0, H, 0))
    o.face("wall", (0, 0, 0), (0, H, 0), (0, H, D), (0, 0, D))
    o.face("wall", (W, 0, 0), (W, 0, D), (W, H, D), (W, H, 0))
    # Window patch on the +x wall, facing into the room, between two curtains.
    o.face("window", (W - 0.01, 1.0, 2.4), (W - 0.01, 1.0, 3.6), (W - 0.01, 2.1, 3.6), (W - 0.01, 2.1, 2.4))
    o.box("curtain", (W - 0.25, 0.3, 2.0), (W - 0.2, 2.5, 2.5))
    o.box("curtain", (W - 0.25, 0.3, 3.5), (W - 0.2, 2.5, 4.0))
    # Uplight: an emitter facing the ceiling inside a shade with a closed bottom.
    lx, lz = 2.5, 3.0
    o.face("lamp", (lx - 0.12, 2.3, lz - 0.12), (lx - 0.12, 2.3, lz + 0.12), (lx + 0.12, 2.3, lz + 0.12), (lx + 0.12, 2.3, lz - 0.12))
    o.cylinder("shade", (lx, 2.2, lz), 0.3, 0.22, 48, caps=False)
    o.disk("shade", (lx, 2.2, lz), 0.3, 48, up=False)
    o.disk("shade", (lx, 2.201, lz), 0.3, 48, up=True)
    o.cylinder("metal", (lx, 2.42, lz), 0.008, H - 2.42, 8, caps=False)
    # Rug, table and chairs.
    o.face("rug", (1.2, 0.005, 1.8), (1.2, 0.005, 4.4), (3.8, 0.005, 4.4), (3.8, 0.005, 1.8))
    o.box("wood", (1.7, 0.72, 2.5), (3.3, 0.77, 3.5))
    for x, z in ((1.78, 2.58), (3.22, 2.58), (1.78, 3.42), (3.22, 3.42)):
        o.cylinder("wood", (x, 0.0, z), 0.035, 0.72, 24)
    for cx, cz, back in ((2.1, 2.1, -1), (2.9, 2.1, -1), (2.1, 3.9, 1), (2.9, 3.9, 1)):
        o.box("fabric_blue", (cx - 0.22, 0.43, cz - 0.22), (cx + 0.22, 0.48, cz + 0.22))
        bz = cz + back * 0.2
        o.box("wood", (cx - 0.22, 0.48, bz - 0.02), (cx + 0.22, 0.95, bz + 0.02))
        for dx in (-0.19, 0.19):
            for dz in (-0.19, 0.19):
                o.cylinder("wood", (cx + dx, 0.0, cz + dz), 0.02, 0.43, 16)
    # Sofa against the -z wall.
    o.box("fabric_red", (1.0, 0.0, 0.1), (3.6, 0.42, 0.95))
    o.box("fabric_red", (1.0, 0.42, 0.1), (3.6, 0.95, 0.3))
    o.box("fabric_red", (0.8, 0.0, 0.1), (1.0, 0.65, 0.95))
    o.box("fabric_red", (3.6, 0.0, 0.1), (3.8, 0.65, 0.95))
    # Bookshelf on the -x wall, full of books.
    rng = random.Random(7)
    o.box("wood", (0.02, 0.0, 1.0), (0.4, 2.2, 1.04))
    o.box("wood", (0.02, 0.0, 3.46), (0.4, 2.2, 3.5))
    for k in range(6):
        y = 0.02 + k * 0.42
        o.box("wood", (0.02, y, 1.04), (0.4, y + 0.03, 3.46))
        if k == 5:
            break
        z = 1.06
        while True:
            w = rng.uniform(0.025, 0.06)
            if z + w > 3.44:
                break
            h = rng.uniform(0.22, 0.36)
            dpt = rng.uniform(0.2, 0.3)
            o.box(rng.choice(["book_a", "book_b", "book_c", "book_d", "paper"]), (0.05, y + 0.03, z), (0.05 + dpt, y + 0.03 + h, z + w))
            z += w + rng.uniform(0.0, 0.01)
    # Objects: a glossy sphere and a torus on the table, a mirror ball and two vases on the floor,
    # a glass sphere on a shelf, a mirror on the +z wall.
    o.sphere("gloss_gold", (2.2, 0.77 + 0.15, 3.0), 0.15, 96, 48)
    o.torus("ceramic", (2.85, 0.77 + 0.05, 3.0), 0.14, 0.05, 96, 32)
    o.sphere("mirror", (4.2, 0.3, 4.8), 0.3, 96, 48)
    o.cylinder("ceramic", (4.3, 0.0, 1.0), 0.15, 0.6, 64)
    o.sphere("ceramic", (4.3, 0.75, 1.0), 0.16, 64, 32)
    o.sphere("glass", (0.25, 0.87 + 0.12, 2.2), 0.12, 64, 32)
    o.box("mirror", (1.5, 0.9, D - 0.03), (3.5, 2.0, D - 0.01))
    o.box("wood", (1.45, 0.85, D - 0.035), (3.55, 0.9, D - 0.01))
    mtl = """# Room materials.
newmtl floor
Kd 0.45 0.3 0.18
newmtl ceiling
Kd 0.85 0.85 0.85
newmtl wall
Kd 0.75 0.72 0.66
newmtl window
Kd 0 0 0
Ke 5 5.5 6.5
newmtl curtain
Kd 0.8 0.75 0.6
newmtl lamp
Kd 0 0 0
Ke 120 100 75
newmtl shade
Kd 0.7 0.6 0.45
newmtl metal
illum 2
Kd 0.05 0.05 0.05
Ks 0.6 0.6 0.6
Ns 200
newmtl rug
Kd 0.5 0.12 0.1
newmtl wood
Kd 0.35 0.2 0.1
newmtl fabric_blue
Kd 0.12 0.2 0.45
newmtl fabric_red
Kd 0.5 0.1 0.08
newmtl book_a
Kd 0.6 0.1 0.1
newmtl book_b
Kd 0.1 0.3 0.55
newmtl book_c
Kd 0.15 0.45 0.15
newmtl book_d
Kd 0.7 0.55 0.2
newmtl paper
Kd 0.8 0.78 0.7
newmtl gloss_gold
Kd 0.1 0.1 0.1
Ks 0.9 0.7 0.3
Pr 0.25
newmtl ceramic
Kd 0.8 0.8 0.75
newmtl mirror
illum 3
Ks 0.92 0.92 0.92
newmtl glass
illum 7
Ni 1.5
Tf 1 1 1
"""
    header = "# Room: a furnished interior lit mostly indirectly (written by make_scenes.py).\n"
    o.write("room", header, mtl)
    with open(os.path.join(HERE, "room.camera"), "w") as f:
        f.write("# Room: from the front-left corner towards the window and the table.\n"
                "position 0.6 1.55 0.35\nlook_at 3.0 0.9 3.6\nup 0 1 0\nvfov 62\nresolution 512 384\n")


def light_guide():
    o = Obj()
    X, Z, Y0, Y1 = 20.0, 15.0, 1.0, 1.6  # the plate, in centimetres
    # The plate: a closed box wound outwards, so its normals say outside from inside.
    o.box("acrylic", (0.0, Y0, 0.0), (X, Y1, Z))
    # Extraction dots just inside the lower face, larger far from the LED (a common layout).
    for i in range(19):
        x = 1.0 + i
        r = 0.12 + 0.26 * (x / X)
        for j in range(14):
            z = 1.0 + j
            o.disk("dot", (x, Y0 + 0.02, z), r, 12, up=True)
    # The LED strip facing the plate's edge, in a white housing that hides it from the camera.
    o.face("led", (-0.1, Y0 + 0.05, 0.3), (-0.1, Y1 - 0.05, 0.3), (-0.1, Y1 - 0.05, Z - 0.3), (-0.1, Y0 + 0.05, Z - 0.3))
    o.box("housing", (-0.6, Y1 + 0.02, -0.2), (0.8, Y1 + 0.1, Z + 0.2))
    o.box("housing", (-0.6, Y0 - 0.12, -0.2), (0.8, Y0 - 0.04, Z + 0.2))
    o.box("housing", (-0.6, Y0 - 0.04, -0.2), (-0.5, Y1 + 0.02, Z + 0.2))
    o.box("housing", (-0.5, Y0 - 0.04, -0.2), (-0.02, Y1 + 0.02, -0.1))
    o.box("housing", (-0.5, Y0 - 0.04, Z + 0.1), (-0.02, Y1 + 0.02, Z + 0.2))
    # The reflector under the plate and a dark table under everything.
    o.face("reflector", (-0.5, Y0 - 0.2, -0.5), (-0.5, Y0 - 0.2, Z + 0.5), (X + 0.5, Y0 - 0.2, Z + 0.5), (X + 0.5, Y0 - 0.2, -0.5))
    o.face("table", (-40, 0, -40), (-40, 0, 60), (60, 0, 60), (60, 0, -40))
    mtl = """# Light Guide materials.
newmtl acrylic
illum 7
Ni 1.49
Tf 1 1 1
newmtl dot
Kd 0.9 0.9 0.9
newmtl led
Kd 0 0 0
Ke 60 60 55
newmtl housing
Kd 0.85 0.85 0.85
newmtl reflector
Kd 0.9 0.9 0.9
newmtl table
Kd 0.05 0.05 0.06
"""
    header = "# Light Guide: an edge-lit acrylic plate with extraction dots (written by make_scenes.py).\n"
    o.write("light_guide", header, mtl)
    with open(os.path.join(HERE, "light_guide.camera"), "w") as f:
        f.write("# Light Guide: from above, at an angle; the LED edge is on the right.\n"
                "position 10 22 -14\nlook_at 10 1 7.2\nup 0 1 0\nvfov 38\nresolution 512 384\n")


def cornell_fog():
    """The Cornell Box (its geometry and materials) filled with a thin fog."""
    with open(os.path.join(HERE, "cornell_box.obj")) as f:
        obj = f.read()
    with open(os.path.join(HERE, "cornell_fog.obj"), "w") as f:
        f.write("# The Cornell Box filled with fog: cornell_box.obj, with media in cornell_fog.camera\n"
                "# (written by make_scenes.py).\n" + obj)
    with open(os.path.join(HERE, "cornell_box.camera")) as f:
        camera = f.read()
    with open(os.path.join(HERE, "cornell_fog.camera"), "w") as f:
        f.write(camera + "# A thin fog everywhere (coefficients per millimetre): about a third of the light\n"
                "# scatters once across the box.\n"
                "medium fog sigma_a 0.0001 0.0001 0.0001 sigma_s 0.0006 0.0006 0.0006 g 0.2\n"
                "ambient fog\n")
    print("cornell_fog.obj: the Cornell Box in fog")


def fog_caustic():
    """A spot (an emitter at the top of a black tube) shining through a glass ball in fog: the
    ball focuses the beam into a volumetric caustic and a bright spot on the floor."""
    o = Obj()
    o.face("floor", (-80, 0, -80), (-80, 0, 80), (80, 0, 80), (80, 0, -80))
    o.face("wall", (-80, 0, 60), (-80, 90, 60), (80, 90, 60), (80, 0, 60))
    # The spot: a tube open at the bottom, the emitter near its top facing down.
    o.cylinder("tube", (0, 52, 0), 3.0, 12.0, 32, caps=False)
    o.disk("tube", (0, 64, 0), 3.0, 32, up=True)
    o.disk("spot", (0, 63.5, 0), 2.9, 32, up=False)
    # The glass ball: nothing inside it (its interior is vacuum, the fog is around it).
    o.sphere("glass", (0, 30, 0), 9.0, 96, 48)
    mtl = """# Fog caustic materials.
newmtl floor
Kd 0.6 0.6 0.6
newmtl wall
Kd 0.5 0.5 0.5
newmtl tube
Kd 0.02 0.02 0.02
newmtl spot
Kd 0 0 0
Ke 600 560 500
newmtl glass
illum 7
Ni 1.5
Tf 1 1 1
bpm_interior vacuum
"""
    header = "# A spot through a glass ball in fog: a volumetric caustic (written by make_scenes.py).\n"
    o.write("fog_caustic", header, mtl)
    with open(os.path.join(HERE, "fog_caustic.camera"), "w") as f:
        f.write("# Fog caustic: from the side, the spot above the ball.\n"
                "position 0 32 -120\nlook_at 0 28 0\nup 0 1 0\nvfov 42\nresolution 384 384\n"
                "medium fog sigma_a 0.002 0.002 0.002 sigma_s 0.012 0.012 0.012 g 0.3\n"
                "ambient fog\n")


def caustic_glass():
    """The classic caustic: a small bright disk light above a glass ball (IOR 1.5) that focuses
    it onto a diffuse floor, with a back wall and two side walls and no ceiling. A ball lens of
    radius R has a focal length n R / (2 (n - 1)) = 12 cm from its centre; the light is 54 cm
    above the centre, so the image of the light falls 15.4 cm below it, just above the floor."""
    o = Obj()
    o.face("floor", (-50, 0, -60), (-50, 0, 45), (50, 0, 45), (50, 0, -60))
    o.face("wall", (-50, 0, 45), (-50, 60, 45), (50, 60, 45), (50, 0, 45))
    o.face("wall", (-50, 0, -60), (-50, 60, -60), (-50, 60, 45), (-50, 0, 45))
    o.face("wall", (50, 0, 45), (50, 60, 45), (50, 60, -60), (50, 0, -60))
    # The light: a disk of radius 1.5 cm, 70 cm above the floor, facing down.
    o.disk("light", (0, 70, 0), 1.5, 24, up=False)
    # The ball: radius 8 cm, floating with its bottom 8 cm above the floor.
    o.sphere("glass", (0, 16, 0), 8.0, 64, 32)
    mtl = """# Caustic glass materials.
newmtl floor
Kd 0.7 0.7 0.7
newmtl wall
Kd 0.6 0.6 0.6
newmtl light
Kd 0 0 0
Ke 1000 1000 950
newmtl glass
illum 7
Ni 1.5
Tf 1 1 1
"""
    header = "# Caustic glass: a small light, a glass ball and the caustic it focuses on the floor (written by make_scenes.py).\n"
    o.write("caustic_glass", header, mtl)
    with open(os.path.join(HERE, "caustic_glass.camera"), "w") as f:
        f.write("# Caustic glass: from the open front, above, looking down at the ball and its caustic.\n"
                "position 0 40 -75\nlook_at 0 6 5\nup 0 1 0\nvfov 38\nresolution 320 240\n")


if __name__ == "__main__":
    room()
    light_guide()
    cornell_fog()
    fog_caustic()
    caustic_glass()
