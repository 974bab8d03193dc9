"""Triangle meshes: PLY (written through open3d, read through plyfile) and Wavefront OBJ + MTL + texture image with
per-wedge UVs.

OBJ is written and parsed here because the open3d and trimesh OBJ writers merge or rename UV wedges and textures,
while other tools (Blender, MeshLab, EasyMocap) expect exactly `f v/vt` with the texture named in the MTL.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from smplxlite.errors import SmplxliteError
from smplxlite.io.atomic import atomic_path, write_text_atomic
from smplxlite.io.images import read_image, write_image


class MeshFileError(SmplxliteError):
    """A mesh file is missing, unreadable or malformed; the message names the file and the line."""


@dataclass
class Mesh:
    """A triangle mesh in metres.

    vertices: (N, 3) float64; faces: (F, 3) int64 vertex ids; vertex_colors: (N, 3) in [0, 1] or None;
    vertex_normals: (N, 3) or None; uvs: (T, 2) texture coordinates (OpenGL convention, v up) or None;
    uv_faces: (F, 3) int64 ids into uvs, one per face corner (wedge), or None; texture: (H, W, 3) float32 or None.
    """

    vertices: np.ndarray
    faces: np.ndarray
    vertex_colors: np.ndarray | None = None
    vertex_normals: np.ndarray | None = None
    uvs: np.ndarray | None = None
    uv_faces: np.ndarray | None = None
    texture: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.vertices = np.asarray(self.vertices, dtype=np.float64).reshape(-1, 3)
        self.faces = np.asarray(self.faces, dtype=np.int64).reshape(-1, 3)
        if len(self.faces) and (self.faces.min() < 0 or self.faces.max() >= len(self.vertices)):
            raise MeshFileError(
                f"face ids must lie in [0, {len(self.vertices)}), found {self.faces.min()}..{self.faces.max()}"
            )
        if (self.uvs is None) != (self.uv_faces is None):
            raise MeshFileError("uvs and uv_faces must be given together")
        if self.uv_faces is not None:
            self.uvs = np.asarray(self.uvs, dtype=np.float64).reshape(-1, 2)
            self.uv_faces = np.asarray(self.uv_faces, dtype=np.int64).reshape(-1, 3)
            if self.uv_faces.shape != self.faces.shape:
                raise MeshFileError(f"uv_faces {self.uv_faces.shape} must match faces {self.faces.shape}")


def read_mesh(path: str | os.PathLike) -> Mesh:
    """Read a PLY or OBJ triangle mesh (OBJ with its MTL texture when present)."""
    path = Path(path)
    if not path.is_file():
        raise MeshFileError(f"{path}: file not found")
    if path.suffix.lower() == ".obj":
        return _read_obj(path)
    if path.suffix.lower() == ".ply":
        return _read_ply(path)
    raise MeshFileError(f"{path}: unsupported mesh format (use .ply or .obj)")


def write_mesh(path: str | os.PathLike, mesh: Mesh) -> None:
    """Write a mesh atomically: .ply (binary, with vertex colours and normals when set) or .obj (+ .mtl and
    a PNG texture named after the OBJ when the mesh has UVs and a texture)."""
    path = Path(path)
    if path.suffix.lower() == ".obj":
        _write_obj(path, mesh)
    elif path.suffix.lower() == ".ply":
        _write_ply(path, mesh)
    else:
        raise MeshFileError(f"{path}: unsupported mesh format (use .ply or .obj)")


def _read_ply(path: Path) -> Mesh:
    # plyfile, not open3d: open3d's reader crashes the process on some malformed files (tests/test_fuzz_readers.py)
    from plyfile import PlyData, PlyParseError

    try:
        try:  # triangles read as one (F, 3) array; polygons of other sizes take plyfile's slower general path
            ply = PlyData.read(str(path), known_list_len={"face": {"vertex_indices": 3}})
        except PlyParseError:
            ply = PlyData.read(str(path))
    except (PlyParseError, ValueError, EOFError, UnicodeDecodeError, MemoryError) as error:
        raise MeshFileError(f"{path}: not a readable PLY file: {error}") from error
    elements = {element.name: element.data for element in ply.elements}
    vertex = elements.get("vertex")
    if vertex is None or not {"x", "y", "z"} <= set(vertex.dtype.names or ()):
        raise MeshFileError(f"{path}: no vertex element with x, y, z properties")
    colors = _ply_columns(vertex, ("red", "green", "blue"))
    if colors is not None and vertex.dtype["red"].kind in "ui":
        colors = colors / np.iinfo(vertex.dtype["red"]).max
    faces = _ply_triangles(path, elements.get("face"))
    try:  # the Mesh checks the face ids against the vertices
        mesh = Mesh(
            vertices=_ply_columns(vertex, ("x", "y", "z")),
            faces=faces,
            vertex_colors=colors,
            vertex_normals=_ply_columns(vertex, ("nx", "ny", "nz")),
        )
    except MeshFileError as error:
        raise MeshFileError(f"{path}: {error}") from error
    return _checked(path, mesh)


def _ply_columns(vertex: np.ndarray, names: tuple[str, ...]) -> np.ndarray | None:
    """(N, len(names)) float64 of a PLY vertex element's properties `names`, or None when one is absent."""
    if not set(names) <= set(vertex.dtype.names):
        return None
    return np.stack([np.asarray(vertex[name], dtype=np.float64) for name in names], axis=1)


def _ply_triangles(path: Path, face: np.ndarray | None) -> np.ndarray:
    """(F, 3) vertex ids of a PLY face element; polygons of more than 3 corners are split into fans."""
    if face is None or len(face) == 0:
        return np.zeros((0, 3), dtype=np.int64)
    name = next((name for name in ("vertex_indices", "vertex_index") if name in face.dtype.names), None)
    if name is None:
        raise MeshFileError(f"{path}: the face element has no vertex_indices property")
    polygons = face[name]
    if polygons.dtype != object:
        return polygons.astype(np.int64).reshape(-1, 3)
    short = [index for index, polygon in enumerate(polygons) if len(polygon) < 3]
    if short:
        raise MeshFileError(f"{path}: face {short[0]} has {len(polygons[short[0]])} corners ({len(short)} such faces)")
    return np.concatenate([np.c_[np.full(len(p) - 2, p[0]), p[1:-1], p[2:]].astype(np.int64) for p in polygons], axis=0)


def _write_ply(path: Path, mesh: Mesh) -> None:
    import open3d as o3d

    legacy = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(mesh.vertices), o3d.utility.Vector3iVector(mesh.faces.astype(np.int32))
    )
    if mesh.vertex_colors is not None:
        legacy.vertex_colors = o3d.utility.Vector3dVector(np.asarray(mesh.vertex_colors, dtype=np.float64))
    if mesh.vertex_normals is not None:
        legacy.vertex_normals = o3d.utility.Vector3dVector(np.asarray(mesh.vertex_normals, dtype=np.float64))
    with atomic_path(path) as temporary:
        if not o3d.io.write_triangle_mesh(str(temporary), legacy, write_ascii=False, print_progress=False):
            raise MeshFileError(f"{path}: open3d could not write the mesh")


def _write_obj(path: Path, mesh: Mesh) -> None:
    lines = []
    textured = mesh.uv_faces is not None
    if textured and mesh.texture is not None:
        material, texture_name = path.stem, f"{path.stem}.png"
        write_image(path.with_name(texture_name), mesh.texture)  # row 0 is the top, at v = 1
        write_text_atomic(
            path.with_suffix(".mtl"),
            f"newmtl {material}\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nillum 1\nmap_Kd {texture_name}\n",
        )
        lines += [f"mtllib {path.stem}.mtl", f"usemtl {material}"]
    lines += [f"v {x:.7g} {y:.7g} {z:.7g}" for x, y, z in mesh.vertices]
    if textured:
        lines += [f"vt {u:.7g} {v:.7g}" for u, v in mesh.uvs]
        corners = np.stack([mesh.faces + 1, mesh.uv_faces + 1], axis=-1).reshape(-1, 6)
        lines += [f"f {a}/{ta} {b}/{tb} {c}/{tc}" for a, ta, b, tb, c, tc in corners]
    else:
        lines += [f"f {a} {b} {c}" for a, b, c in mesh.faces + 1]
    write_text_atomic(path, "\n".join(lines) + "\n")


def _read_obj(path: Path) -> Mesh:
    try:
        text = path.read_text()
    except UnicodeDecodeError as error:
        raise MeshFileError(f"{path}: not a text OBJ file: {error}") from error
    fast = _read_obj_triangles(path, text)
    if fast is not None:
        return _checked(path, fast)
    vertices, uvs, faces, uv_faces = [], [], [], []
    texture_file = None
    for number, line in enumerate(text.splitlines(), start=1):
        fields = line.split()
        if not fields or fields[0].startswith("#"):
            continue
        try:
            if fields[0] == "v":
                vertices.append([float(value) for value in _exactly(fields[1:4], 3, "x y z")])
            elif fields[0] == "vt":
                uvs.append([float(value) for value in _exactly(fields[1:3], 2, "u v")])
            elif fields[0] == "f":
                corners = [corner.split("/") for corner in fields[1:]]
                ids = [_obj_index(corner[0], len(vertices)) for corner in corners]
                uv_ids = [
                    _obj_index(corner[1], len(uvs)) if len(corner) > 1 and corner[1] else -1 for corner in corners
                ]
                for k in range(1, len(ids) - 1):  # fan triangulation of polygons
                    faces.append([ids[0], ids[k], ids[k + 1]])
                    uv_faces.append([uv_ids[0], uv_ids[k], uv_ids[k + 1]])
            elif fields[0] == "mtllib":
                texture_file = _texture_from_mtl(path.with_name(" ".join(fields[1:])))
        except (ValueError, IndexError) as error:
            raise MeshFileError(f"{path}:{number}: malformed line '{line.strip()}': {error}") from error
    uv_faces = np.asarray(uv_faces, dtype=np.int64).reshape(-1, 3)
    has_uvs = len(uvs) > 0 and len(uv_faces) > 0 and uv_faces.min() >= 0
    texture = read_image(texture_file)[:, :, :3] if has_uvs and texture_file is not None else None
    mesh = Mesh(
        vertices=np.asarray(vertices),
        faces=np.asarray(faces),
        uvs=np.asarray(uvs) if has_uvs else None,
        uv_faces=uv_faces if has_uvs else None,
        texture=texture,
    )
    return _checked(path, mesh)


def _exactly(values: list[str], count: int, what: str) -> list[str]:
    if len(values) < count:
        raise ValueError(f"expected {what}")
    return values


def _checked(path: Path, mesh: Mesh) -> Mesh:
    """`mesh` as read from `path`, refused when it has no vertices or non-finite coordinates."""
    if len(mesh.vertices) == 0:
        raise MeshFileError(f"{path}: no vertices (empty mesh file)")
    for name in ("vertices", "uvs"):
        values = getattr(mesh, name)
        if values is not None and not np.all(np.isfinite(values)):
            raise MeshFileError(f"{path}: {int(np.sum(~np.isfinite(values).all(axis=1)))} {name} are not finite")
    return mesh


def _read_obj_triangles(path: Path, text: str) -> Mesh | None:
    """The OBJ files this project writes, parsed with numpy (tens of times faster than line by line): `v x y z`,
    `vt u v` and triangles `f a/ta b/tb c/tc` with positive ids (or `f a b c` without uvs), one material at most.
    None for any other file, which the line parser reads (and reports on, line by line)."""
    lines = text.splitlines()
    kinds = {}
    for line in lines:
        kinds.setdefault(line[:2], []).append(line)
    if set(kinds) - {"v ", "vt", "f ", "mt", "us", "# ", ""}:
        return None
    try:
        vertices = np.array(" ".join(line[2:] for line in kinds.get("v ", [])).split(), dtype=np.float64)
        uvs = np.array(" ".join(line[3:] for line in kinds.get("vt", [])).split(), dtype=np.float64)
        corners = np.array(" ".join(line[2:] for line in kinds.get("f ", [])).replace("/", " ").split(), dtype=np.int64)
    except ValueError:
        return None
    face_lines = len(kinds.get("f ", []))
    per_face = 6 if len(uvs) else 3
    if len(vertices) % 3 or len(uvs) % 2 or len(corners) != per_face * face_lines or not face_lines:
        return None
    corners = corners.reshape(face_lines, 3, per_face // 3) - 1
    vertices, uvs = vertices.reshape(-1, 3), uvs.reshape(-1, 2)
    faces = corners[:, :, 0]
    if faces.min() < 0 or faces.max() >= len(vertices):
        return None
    uv_faces = corners[:, :, 1] if len(uvs) else None
    if uv_faces is not None and (uv_faces.min() < 0 or uv_faces.max() >= len(uvs)):
        return None
    texture = None
    for line in kinds.get("mt", []):
        fields = line.split()
        if fields[0] == "mtllib" and uv_faces is not None:
            texture_file = _texture_from_mtl(path.with_name(" ".join(fields[1:])))
            texture = read_image(texture_file)[:, :, :3] if texture_file is not None else None
    return Mesh(vertices, faces, uvs=uvs if uv_faces is not None else None, uv_faces=uv_faces, texture=texture)


def _obj_index(token: str, count: int) -> int:
    index = int(token)
    resolved = index - 1 if index > 0 else count + index
    if not 0 <= resolved < count:
        raise ValueError(f"index {index} outside 1..{count}")
    return resolved


def _texture_from_mtl(mtl_path: Path) -> Path | None:
    if not mtl_path.is_file():
        return None
    try:
        text = mtl_path.read_text()
    except UnicodeDecodeError as error:
        raise MeshFileError(f"{mtl_path}: not a text MTL file: {error}") from error
    for line in text.splitlines():
        fields = line.split()
        if len(fields) >= 2 and fields[0] == "map_Kd":
            return mtl_path.with_name(" ".join(fields[1:]))
    return None
