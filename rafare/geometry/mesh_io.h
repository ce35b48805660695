#pragma once
// Mesh files. OBJ is read through tinyobjloader (positions, per-vertex UVs and
// colours where present; polygons triangulated); OBJ and binary little-endian
// PLY are written atomically. Errors name the file.
#include <string>

#include "rafare/geometry/triangle_mesh.h"

namespace rafare::geometry {

TriangleMesh read_obj(const std::string& path);
// Reads .obj or .ply (binary little-endian or ASCII, as written by write_ply,
// MeshLab or Blender: vertex x y z [red green blue] and face vertex_indices).
TriangleMesh read_mesh(const std::string& path);

// Writes v/vt/f lines (vt when uvs are present; colours as "v x y z r g b").
void write_obj(const std::string& path, const TriangleMesh& mesh);
// Binary PLY with float xyz, uchar RGB when colours are present, int faces.
void write_ply(const std::string& path, const TriangleMesh& mesh);
// Picks the writer by extension (.obj or .ply); anything else is an error.
void write_mesh(const std::string& path, const TriangleMesh& mesh);

}  // namespace rafare::geometry
