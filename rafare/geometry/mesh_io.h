#pragma once
// Mesh files. OBJ is read through tinyobjloader (positions, per-vertex UVs and
// colours where present; polygons triangulated); OBJ and binary little-endian
// PLY are written atomically. Errors name the file.
#include <string>

#include "rafare/geometry/triangle_mesh.h"

namespace rafare::geometry {

TriangleMesh read_obj(const std::string& path);
// Reads .obj or .ply (binary little-endian or ASCII, as written by write_ply,
// MeshLab or Blender: vertex x y z [red green blue] [nx ny nz] [u v] and face
// vertex_indices [label]; polygons fan-triangulated; other elements skipped).
// OBJ uvs/normals are per corner, TriangleMesh's per vertex: a vertex used
// with two different uvs is duplicated (appended after the file's vertices).
// Throws rafare::Error naming the file on a parse error, an index out of
// range or a non-finite vertex.
TriangleMesh read_mesh(const std::string& path);

// Writes v/vt/vn/f lines (vt when uvs, vn when normals are present; colours as
// "v x y z r g b" with r g b in [0,1]); 9 significant digits (float precision).
void write_obj(const std::string& path, const TriangleMesh& mesh);
// Binary PLY with float xyz (then float nx ny nz, float u v when present),
// uchar RGB when colours are present (round(255 c)), uchar-counted int faces
// and a uchar `label` per face when face_labels are present (read_mesh reads
// all of these back).
void write_ply(const std::string& path, const TriangleMesh& mesh);
// The bytes write_ply writes (binary little-endian PLY), for embedding.
std::string ply_bytes(const TriangleMesh& mesh);
// Picks the writer by extension (.obj or .ply); anything else is an error.
void write_mesh(const std::string& path, const TriangleMesh& mesh);

}  // namespace rafare::geometry
