#pragma once
// A triangle mesh in the cube frame of FACTS.md unless a caller says otherwise:
// x right, y up, z toward the camera, the head inside [-1,1]^3.
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

namespace rafare::geometry {

struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;  // #V positions
  std::vector<Eigen::Vector3i> faces;     // #F vertex indices, counter-clockwise seen from outside
  // Optional per-vertex attributes: empty, or #V entries.
  std::vector<Eigen::Vector3f> colors;    // RGB in [0,1]
  std::vector<Eigen::Vector2f> uvs;       // texture coordinates, (0,0) bottom-left as OBJ
  std::vector<Eigen::Vector3d> normals;   // unit vertex normals
  // Optional per-face attribute: empty, or #F CelebAMask-HQ label ids (FACTS.md, 0..18).
  std::vector<uint8_t> face_labels;

  size_t num_vertices() const { return vertices.size(); }
  size_t num_faces() const { return faces.size(); }
  // Throws rafare::Error (naming `what`) if an index is out of range or an
  // attribute array has the wrong length.
  void validate(const std::string& what = "mesh") const;
};

// Unit face normals (#F), by the right-hand rule; zero for degenerate faces.
std::vector<Eigen::Vector3d> face_normals(const TriangleMesh& mesh);
// Area-weighted unit vertex normals (#V).
std::vector<Eigen::Vector3d> vertex_normals(const TriangleMesh& mesh);
// Total surface area.
double surface_area(const TriangleMesh& mesh);
// Axis-aligned bounds.
void bounds(const TriangleMesh& mesh, Eigen::Vector3d* lo, Eigen::Vector3d* hi);

// Connected components by shared vertices: label per face, returns the count.
int connected_components(const TriangleMesh& mesh, std::vector<int>* face_component);
// The component with the most faces; unreferenced vertices removed, attributes kept.
TriangleMesh largest_connected_component(const TriangleMesh& mesh);
// Drops vertices no face references, remapping faces and per-vertex attributes.
TriangleMesh remove_unreferenced_vertices(const TriangleMesh& mesh);

// Topology checks used by tests and by the generator's assertions.
// Every undirected edge shared by exactly two faces, used once in each direction.
bool is_watertight_and_oriented(const TriangleMesh& mesh);
// V - E + F.
int euler_characteristic(const TriangleMesh& mesh);

}  // namespace rafare::geometry
