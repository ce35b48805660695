#include "rafare/geometry/mesh_io.h"

#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "tests/geometry/shapes.h"

namespace rafare::geometry {
namespace {

namespace fs = std::filesystem;

class MeshIo : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("rafare_mesh_io_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

// A sphere with colours on the 1/255 lattice (exact through uchar PLY), uvs, normals, labels.
TriangleMesh decorated_sphere() {
  TriangleMesh m = test_shapes::geodesic_sphere(3, 0.7);
  for (size_t v = 0; v < m.num_vertices(); ++v) {
    m.colors.emplace_back((v % 256) / 255.0f, ((3 * v) % 256) / 255.0f, ((7 * v) % 256) / 255.0f);
    m.uvs.emplace_back(0.5f + 0.4f * float(m.vertices[v].x()), 0.5f + 0.4f * float(m.vertices[v].y()));
  }
  m.normals = vertex_normals(m);
  for (size_t f = 0; f < m.num_faces(); ++f) m.face_labels.push_back(static_cast<uint8_t>(f % 19));
  return m;
}

void expect_same(const TriangleMesh& a, const TriangleMesh& b, bool labels) {
  ASSERT_EQ(a.num_vertices(), b.num_vertices());
  ASSERT_EQ(a.faces, b.faces);
  ASSERT_EQ(a.colors.size(), b.colors.size());
  ASSERT_EQ(a.uvs.size(), b.uvs.size());
  ASSERT_EQ(a.normals.size(), b.normals.size());
  for (size_t v = 0; v < a.num_vertices(); ++v) {
    EXPECT_LT((a.vertices[v] - b.vertices[v]).norm(), 1e-7);
    if (!a.colors.empty()) EXPECT_LT((a.colors[v] - b.colors[v]).norm(), 1e-6f);
    if (!a.uvs.empty()) EXPECT_LT((a.uvs[v] - b.uvs[v]).norm(), 1e-6f);
    if (!a.normals.empty()) EXPECT_LT((a.normals[v] - b.normals[v]).norm(), 1e-6);
  }
  if (labels) EXPECT_EQ(a.face_labels, b.face_labels);
}

TEST_F(MeshIo, ObjRoundTripWithColoursUvsAndNormals) {
  TriangleMesh m = decorated_sphere();
  write_mesh(path("s.obj"), m);
  const TriangleMesh r = read_mesh(path("s.obj"));
  expect_same(m, r, /*labels=*/false);
  EXPECT_TRUE(r.face_labels.empty());
  // Plain geometry stays plain.
  TriangleMesh plain = test_shapes::box({-1, -1, -1}, {1, 1, 1}, 2);
  write_obj(path("b.obj"), plain);
  const TriangleMesh rb = read_obj(path("b.obj"));
  expect_same(plain, rb, false);
  EXPECT_TRUE(rb.colors.empty() && rb.uvs.empty() && rb.normals.empty());
}

TEST_F(MeshIo, PlyRoundTripKeepsEverything) {
  TriangleMesh m = decorated_sphere();
  write_mesh(path("s.ply"), m);
  expect_same(m, read_mesh(path("s.ply")), /*labels=*/true);
  TriangleMesh plain = test_shapes::planar_patch(0.5, 3);
  write_ply(path("p.PLY"), plain);  // extensions are case-insensitive
  const TriangleMesh rp = read_mesh(path("p.PLY"));
  expect_same(plain, rp, false);
  EXPECT_TRUE(rp.colors.empty());
}

TEST_F(MeshIo, ReadsAsciiPlyWithQuadsAndExtraElements) {
  write_file_atomically(path("a.ply"),
                        "ply\nformat ascii 1.0\ncomment hand written\n"
                        "element vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                        "property uchar red\nproperty uchar green\nproperty uchar blue\n"
                        "element face 1\nproperty list uchar int vertex_indices\n"
                        "element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n"
                        "0 0 0 255 0 0\n1 0 0 0 255 0\n1 1 0 0 0 255\n0 1 0.5 51 102 153\n4 0 1 2 3\n0 1\n");
  const TriangleMesh m = read_mesh(path("a.ply"));
  ASSERT_EQ(m.num_vertices(), 4u);
  ASSERT_EQ(m.num_faces(), 2u);
  EXPECT_EQ(m.faces[0], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(m.faces[1], Eigen::Vector3i(0, 2, 3));
  EXPECT_DOUBLE_EQ(m.vertices[3].z(), 0.5);
  EXPECT_NEAR(m.colors[3].x(), 0.2f, 1e-6f);
  EXPECT_NEAR(m.colors[1].y(), 1.0f, 1e-6f);
}

TEST_F(MeshIo, ObjSeamDuplicatesVerticesWithTwoUvs) {
  write_file_atomically(path("seam.obj"),
                        "v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nv 1 1 0 1 1 1\n"
                        "vt 0 0\nvt 1 0\nvt 0 1\nvt 1 1\nvt 0.5 0.5\n"
                        "f 1/1 2/2 3/3\nf 2/5 4/4 3/3\n");
  const TriangleMesh m = read_obj(path("seam.obj"));
  ASSERT_EQ(m.num_vertices(), 5u);  // vertex 2 is used with uv 2 and uv 5
  ASSERT_EQ(m.uvs.size(), 5u);
  ASSERT_EQ(m.colors.size(), 5u);
  EXPECT_EQ(m.faces[1][0], 4);
  EXPECT_EQ(m.vertices[4], m.vertices[1]);
  EXPECT_EQ(m.colors[4], m.colors[1]);
  EXPECT_EQ(m.uvs[4], Eigen::Vector2f(0.5f, 0.5f));
  EXPECT_EQ(m.uvs[1], Eigen::Vector2f(1.0f, 0.0f));
  EXPECT_EQ(m.colors[2], Eigen::Vector3f(0, 0, 1));
}

TEST_F(MeshIo, ErrorsNameTheFileAndTheValidExtensions) {
  const TriangleMesh m = test_shapes::geodesic_sphere(1);
  for (const std::string name : {"missing.obj", "missing.ply"}) {
    try {
      read_mesh(path(name));
      FAIL() << "no error for " << name;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(path(name)), std::string::npos) << e.what();
    }
  }
  try {
    write_mesh(path("x.stl"), m);
    FAIL();
  } catch (const Error& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find(".stl"), std::string::npos) << w;
    EXPECT_NE(w.find(".obj, .ply"), std::string::npos) << w;
  }
  EXPECT_THROW(read_mesh(path("x.off")), Error);
  EXPECT_FALSE(fs::exists(path("x.stl")));
  // A truncated binary PLY is an error, not a short mesh.
  write_ply(path("t.ply"), m);
  std::string bytes = read_file(path("t.ply"));
  write_file_atomically(path("t.ply"), bytes.substr(0, bytes.size() - 7));
  EXPECT_THROW(read_mesh(path("t.ply")), Error);
}

}  // namespace
}  // namespace rafare::geometry
