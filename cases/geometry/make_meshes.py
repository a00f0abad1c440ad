"""Writes the Gmsh meshes of the cases (MSH 4.1, ASCII) with the Gmsh Python API.

    pip install gmsh==4.13.1 && python3 make_meshes.py

The files are committed, so running the cases and tests needs no Gmsh. Each mesh has a physical group
`body` (every cell: Gmsh writes only the elements of physical groups) and one named `clamp` (the held
part), which a case clamps with `[solid.fem] clamp_groups = ["clamp"]`.
"""
import math

import gmsh


def start(name):
    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
    gmsh.model.add(name)


def finish(path, dim, order):
    gmsh.option.setNumber("Mesh.RecombineAll", 1)
    gmsh.option.setNumber("Mesh.SecondOrderIncomplete", 0)
    gmsh.model.mesh.generate(dim)
    if order > 1:
        gmsh.model.mesh.setOrder(order)
    gmsh.write(path)
    gmsh.finalize()


def cantilever_2d():
    """The plate of cantilever_gravity_2d.toml (x in [-0.02, 0.2], y in [-0.01, 0.01]), clamped over
    x < 0, in unstructured quadrangles of about 5 mm (Frontal-Delaunay for quads), second order (Q9)."""
    start("cantilever_q9")
    occ = gmsh.model.occ
    clamp = occ.addRectangle(-0.02, -0.01, 0.0, 0.02, 0.02)
    beam = occ.addRectangle(0.0, -0.01, 0.0, 0.2, 0.02)
    occ.fragment([(2, clamp)], [(2, beam)])
    occ.synchronize()
    gmsh.option.setNumber("Mesh.Algorithm", 8)
    gmsh.option.setNumber("Mesh.MeshSizeMin", 0.005)
    gmsh.option.setNumber("Mesh.MeshSizeMax", 0.005)
    surfaces = [t for (_, t) in gmsh.model.getEntities(2)]
    gmsh.model.addPhysicalGroup(2, surfaces, name="body")
    held = [t for t in surfaces if gmsh.model.occ.getCenterOfMass(2, t)[0] < 0.0]
    gmsh.model.addPhysicalGroup(2, held, name="clamp")
    finish("cantilever_q9.msh", 2, 2)


def cantilever_3d():
    """The 3D cantilever of tests/fem_solid.rs (x in [-0.02, 0.2], y in [-0.01, 0.01], z in [0, 0.02]),
    clamped over x < 0: a transfinite, recombined block of hexahedra (2 through the thickness and the
    width, 2 + 20 along), second order (hex27)."""
    start("cantilever_hex27")
    occ = gmsh.model.occ
    clamp = occ.addBox(-0.02, -0.01, 0.0, 0.02, 0.02, 0.02)
    beam = occ.addBox(0.0, -0.01, 0.0, 0.2, 0.02, 0.02)
    occ.fragment([(3, clamp)], [(3, beam)])
    occ.synchronize()
    for (_, c) in gmsh.model.getEntities(1):
        lo = gmsh.model.getBoundingBox(1, c)
        length = max(lo[3] - lo[0], lo[4] - lo[1], lo[5] - lo[2])
        gmsh.model.mesh.setTransfiniteCurve(c, max(2, round(length / 0.01)) + 1)
    for (_, s) in gmsh.model.getEntities(2):
        gmsh.model.mesh.setTransfiniteSurface(s)
    for (_, v) in gmsh.model.getEntities(3):
        gmsh.model.mesh.setTransfiniteVolume(v)
    volumes = [t for (_, t) in gmsh.model.getEntities(3)]
    gmsh.model.addPhysicalGroup(3, volumes, name="body")
    held = [t for t in volumes if gmsh.model.occ.getCenterOfMass(3, t)[0] < 0.0]
    gmsh.model.addPhysicalGroup(3, held, name="clamp")
    gmsh.option.setNumber("Mesh.Recombine3DAll", 1)
    finish("cantilever_hex27.msh", 3, 2)


def quarter_ring():
    """A curved cantilever (curved_cantilever_2d.toml): the quarter of the ring 0.1 < r < 0.12 m about
    the origin with x > 0, y < 0, and above its end on the x axis a clamp block [0.1, 0.12] x [0, 0.02];
    the end on the negative y axis is free. Unstructured quadrangles of about 4 mm, second order (Q9)."""
    start("quarter_ring")
    occ = gmsh.model.occ
    outer = occ.addDisk(0.0, 0.0, 0.0, 0.12, 0.12)
    inner = occ.addDisk(0.0, 0.0, 0.0, 0.1, 0.1)
    ring, _ = occ.cut([(2, outer)], [(2, inner)])
    keep = occ.addRectangle(0.0, -0.2, 0.0, 0.2, 0.2)
    quarter, _ = occ.intersect(ring, [(2, keep)])
    clamp = occ.addRectangle(0.1, 0.0, 0.0, 0.02, 0.02)
    occ.fragment(quarter, [(2, clamp)])
    occ.synchronize()
    gmsh.option.setNumber("Mesh.Algorithm", 8)
    gmsh.option.setNumber("Mesh.MeshSizeMin", 0.004)
    gmsh.option.setNumber("Mesh.MeshSizeMax", 0.004)
    surfaces = [t for (_, t) in gmsh.model.getEntities(2)]
    gmsh.model.addPhysicalGroup(2, surfaces, name="body")
    held = [t for t in surfaces if gmsh.model.occ.getCenterOfMass(2, t)[1] > 0.0]
    gmsh.model.addPhysicalGroup(2, held, name="clamp")
    finish("quarter_ring_q9.msh", 2, 2)


if __name__ == "__main__":
    cantilever_2d()
    cantilever_3d()
    quarter_ring()
