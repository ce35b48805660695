#include "rafare/geometry/mesh_io.h"

#include <tiny_obj_loader.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"

namespace rafare::geometry {

namespace {

std::string extension_of(const std::string& path) {
  const auto slash = path.find_last_of('/');
  const auto dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  std::string ext = path.substr(dot);
  for (auto& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

void require_readable(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error("mesh file '" + path + "': cannot open for reading (missing or unreadable)");
}

// ---------------------------------------------------------------- PLY reader

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

PlyType ply_type(const std::string& name, const std::string& path) {
  static const std::map<std::string, PlyType> table = {
      {"char", PlyType::kInt8},     {"int8", PlyType::kInt8},     {"uchar", PlyType::kUint8},
      {"uint8", PlyType::kUint8},   {"short", PlyType::kInt16},   {"int16", PlyType::kInt16},
      {"ushort", PlyType::kUint16}, {"uint16", PlyType::kUint16}, {"int", PlyType::kInt32},
      {"int32", PlyType::kInt32},   {"uint", PlyType::kUint32},   {"uint32", PlyType::kUint32},
      {"float", PlyType::kFloat32}, {"float32", PlyType::kFloat32}, {"double", PlyType::kFloat64},
      {"float64", PlyType::kFloat64}};
  auto it = table.find(name);
  if (it == table.end())
    throw Error("PLY '" + path + "': unknown property type '" + name +
                "' (expected char/uchar/short/ushort/int/uint/float/double or int8..float64)");
  return it->second;
}

size_t ply_size(PlyType t) {
  switch (t) {
    case PlyType::kInt8: case PlyType::kUint8: return 1;
    case PlyType::kInt16: case PlyType::kUint16: return 2;
    case PlyType::kInt32: case PlyType::kUint32: case PlyType::kFloat32: return 4;
    case PlyType::kFloat64: return 8;
  }
  return 0;
}

struct PlyProperty {
  std::string name;
  bool is_list = false;
  PlyType count_type = PlyType::kUint8;
  PlyType type = PlyType::kFloat32;
};

struct PlyElement {
  std::string name;
  int64_t count = 0;
  std::vector<PlyProperty> props;
};

// Reads scalars from either encoding; errors name the file and what ran out.
class PlyCursor {
 public:
  PlyCursor(const std::string& bytes, size_t pos, bool binary, const std::string& path)
      : bytes_(bytes), pos_(pos), binary_(binary), path_(path) {}

  double read(PlyType t) {
    if (!binary_) return read_ascii();
    const size_t n = ply_size(t);
    if (pos_ + n > bytes_.size()) throw Error("PLY '" + path_ + "': binary payload truncated at byte " + std::to_string(pos_));
    const char* p = bytes_.data() + pos_;
    pos_ += n;
    switch (t) {
      case PlyType::kInt8: { int8_t v; std::memcpy(&v, p, 1); return v; }
      case PlyType::kUint8: { uint8_t v; std::memcpy(&v, p, 1); return v; }
      case PlyType::kInt16: { int16_t v; std::memcpy(&v, p, 2); return v; }
      case PlyType::kUint16: { uint16_t v; std::memcpy(&v, p, 2); return v; }
      case PlyType::kInt32: { int32_t v; std::memcpy(&v, p, 4); return v; }
      case PlyType::kUint32: { uint32_t v; std::memcpy(&v, p, 4); return v; }
      case PlyType::kFloat32: { float v; std::memcpy(&v, p, 4); return v; }
      case PlyType::kFloat64: { double v; std::memcpy(&v, p, 8); return v; }
    }
    return 0;
  }

 private:
  double read_ascii() {
    while (pos_ < bytes_.size() && std::isspace(static_cast<unsigned char>(bytes_[pos_]))) ++pos_;
    if (pos_ >= bytes_.size()) throw Error("PLY '" + path_ + "': ASCII payload ends early (fewer values than the header declares)");
    const char* begin = bytes_.data() + pos_;
    char* end = nullptr;
    const double v = std::strtod(begin, &end);
    if (end == begin) throw Error("PLY '" + path_ + "': bad number at byte " + std::to_string(pos_));
    pos_ += static_cast<size_t>(end - begin);
    return v;
  }

  const std::string& bytes_;
  size_t pos_;
  bool binary_;
  const std::string& path_;
};

TriangleMesh read_ply(const std::string& path) {
  const std::string bytes = read_file(path);
  if (bytes.compare(0, 3, "ply") != 0) throw Error("PLY '" + path + "': missing 'ply' magic");
  const auto end_header = bytes.find("end_header");
  if (end_header == std::string::npos) throw Error("PLY '" + path + "': no end_header line");
  size_t payload = bytes.find('\n', end_header);
  if (payload == std::string::npos) throw Error("PLY '" + path + "': header not terminated by a newline");
  ++payload;

  std::istringstream header(bytes.substr(0, end_header));
  std::string line, format;
  std::vector<PlyElement> elements;
  while (std::getline(header, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ls(line);
    std::string key;
    ls >> key;
    if (key == "format") {
      ls >> format;
    } else if (key == "element") {
      PlyElement e;
      ls >> e.name >> e.count;
      if (!ls || e.count < 0) throw Error("PLY '" + path + "': bad element line '" + line + "'");
      elements.push_back(e);
    } else if (key == "property") {
      if (elements.empty()) throw Error("PLY '" + path + "': property before any element: '" + line + "'");
      PlyProperty p;
      std::string t;
      ls >> t;
      if (t == "list") {
        std::string ct, it;
        ls >> ct >> it >> p.name;
        p.is_list = true;
        p.count_type = ply_type(ct, path);
        p.type = ply_type(it, path);
      } else {
        ls >> p.name;
        p.type = ply_type(t, path);
      }
      if (!ls) throw Error("PLY '" + path + "': bad property line '" + line + "'");
      elements.back().props.push_back(p);
    }
  }
  bool binary;
  if (format == "ascii") binary = false;
  else if (format == "binary_little_endian") binary = true;
  else throw Error("PLY '" + path + "': format '" + format + "' not supported (expected ascii or binary_little_endian)");

  TriangleMesh mesh;
  PlyCursor cur(bytes, payload, binary, path);
  for (const auto& e : elements) {
    if (e.name == "vertex") {
      int ix = -1, iy = -1, iz = -1, ir = -1, ig = -1, ib = -1, inx = -1, iny = -1, inz = -1, iu = -1, iv = -1;
      for (int i = 0; i < static_cast<int>(e.props.size()); ++i) {
        const auto& n = e.props[i].name;
        if (n == "x") ix = i; else if (n == "y") iy = i; else if (n == "z") iz = i;
        else if (n == "red" || n == "r") ir = i; else if (n == "green" || n == "g") ig = i;
        else if (n == "blue" || n == "b") ib = i;
        else if (n == "nx") inx = i; else if (n == "ny") iny = i; else if (n == "nz") inz = i;
        else if (n == "u" || n == "s" || n == "texture_u") iu = i;
        else if (n == "v" || n == "t" || n == "texture_v") iv = i;
      }
      if (ix < 0 || iy < 0 || iz < 0) throw Error("PLY '" + path + "': vertex element lacks x, y or z");
      const bool has_rgb = ir >= 0 && ig >= 0 && ib >= 0;
      const bool has_n = inx >= 0 && iny >= 0 && inz >= 0;
      const bool has_uv = iu >= 0 && iv >= 0;
      // Integer colours are 0..255; float colours are already in [0,1].
      const double rgb_scale = has_rgb && ply_size(e.props[ir].type) <= 2 ? 1.0 / 255.0 : 1.0;
      std::vector<double> row(e.props.size());
      mesh.vertices.resize(e.count);
      if (has_rgb) mesh.colors.resize(e.count);
      if (has_n) mesh.normals.resize(e.count);
      if (has_uv) mesh.uvs.resize(e.count);
      for (int64_t v = 0; v < e.count; ++v) {
        for (size_t i = 0; i < e.props.size(); ++i) {
          if (e.props[i].is_list) {
            const auto n = static_cast<int64_t>(cur.read(e.props[i].count_type));
            for (int64_t k = 0; k < n; ++k) cur.read(e.props[i].type);
            row[i] = 0;
          } else {
            row[i] = cur.read(e.props[i].type);
          }
        }
        mesh.vertices[v] = {row[ix], row[iy], row[iz]};
        if (has_rgb)
          mesh.colors[v] = Eigen::Vector3f(row[ir], row[ig], row[ib]) * static_cast<float>(rgb_scale);
        if (has_n) mesh.normals[v] = {row[inx], row[iny], row[inz]};
        if (has_uv) mesh.uvs[v] = Eigen::Vector2f(row[iu], row[iv]);
      }
    } else if (e.name == "face") {
      int ilist = -1, ilabel = -1;
      for (int i = 0; i < static_cast<int>(e.props.size()); ++i) {
        const auto& n = e.props[i].name;
        if (e.props[i].is_list && (n == "vertex_indices" || n == "vertex_index")) ilist = i;
        else if (!e.props[i].is_list && n == "label") ilabel = i;
      }
      if (ilist < 0) throw Error("PLY '" + path + "': face element lacks a vertex_indices list");
      std::vector<int> poly;
      for (int64_t f = 0; f < e.count; ++f) {
        int label = 0;
        for (size_t i = 0; i < e.props.size(); ++i) {
          const auto& p = e.props[i];
          if (p.is_list) {
            const auto n = static_cast<int64_t>(cur.read(p.count_type));
            if (static_cast<int>(i) == ilist) poly.clear();
            for (int64_t k = 0; k < n; ++k) {
              const double x = cur.read(p.type);
              if (static_cast<int>(i) == ilist) poly.push_back(static_cast<int>(x));
            }
          } else {
            const double x = cur.read(p.type);
            if (static_cast<int>(i) == ilabel) label = static_cast<int>(x);
          }
        }
        if (poly.size() < 3) throw Error("PLY '" + path + "': face " + std::to_string(f) + " has fewer than 3 vertices");
        for (size_t k = 1; k + 1 < poly.size(); ++k) {  // fan triangulation
          mesh.faces.emplace_back(poly[0], poly[k], poly[k + 1]);
          if (ilabel >= 0) mesh.face_labels.push_back(static_cast<uint8_t>(label));
        }
      }
    } else {
      for (int64_t r = 0; r < e.count; ++r)
        for (const auto& p : e.props) {
          const int64_t n = p.is_list ? static_cast<int64_t>(cur.read(p.count_type)) : 1;
          for (int64_t k = 0; k < n; ++k) cur.read(p.type);
        }
    }
  }
  mesh.validate("PLY '" + path + "'");
  return mesh;
}

}  // namespace

// ---------------------------------------------------------------- OBJ reader

namespace {

// tinyobjloader reads a coordinate it cannot parse ("nan", "1e999", "x") as
// 0 or Inf without a word: every vertex line is checked first.
void check_obj_vertices(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  for (size_t n = 1; std::getline(in, line); ++n) {
    if (line.size() < 2 || line[0] != 'v' || (line[1] != ' ' && line[1] != '\t')) continue;
    const char* p = line.c_str() + 2;
    for (int k = 0; k < 3; ++k) {
      char* end = nullptr;
      const double x = std::strtod(p, &end);
      if (end == p || !std::isfinite(x))
        throw Error("OBJ '" + path + "': line " + std::to_string(n) + " '" + line.substr(0, 60) +
                    "': expected three finite coordinates");
      p = end;
    }
  }
}

}  // namespace

TriangleMesh read_obj(const std::string& path) {
  require_readable(path);
  check_obj_vertices(path);
  tinyobj::attrib_t attrib;
  std::vector<tinyobj::shape_t> shapes;
  std::vector<tinyobj::material_t> materials;
  std::string warn, err;
  // No material directory: materials are not used, and a missing .mtl is only a warning.
  if (!tinyobj::LoadObj(&attrib, &shapes, &materials, &warn, &err, path.c_str(), nullptr,
                        /*triangulate=*/true, /*default_vcols_fallback=*/false))
    throw Error("OBJ '" + path + "': " + (err.empty() ? "parse failed" : err));

  TriangleMesh mesh;
  const size_t nv = attrib.vertices.size() / 3;
  mesh.vertices.resize(nv);
  for (size_t v = 0; v < nv; ++v)
    mesh.vertices[v] = {attrib.vertices[3 * v], attrib.vertices[3 * v + 1], attrib.vertices[3 * v + 2]};
  if (attrib.colors.size() == 3 * nv && nv > 0) {
    mesh.colors.resize(nv);
    for (size_t v = 0; v < nv; ++v)
      mesh.colors[v] = {attrib.colors[3 * v], attrib.colors[3 * v + 1], attrib.colors[3 * v + 2]};
  }

  // OBJ indexes uvs and normals per corner; TriangleMesh stores them per vertex,
  // so a vertex seen with two different uv indices (a seam) is duplicated.
  const bool want_uv = !attrib.texcoords.empty();
  const bool want_n = !attrib.normals.empty();
  std::vector<int> uv_of(nv, -1), n_of(nv, -1);
  std::map<std::pair<int, int>, int> split;  // (vertex, uv index) -> duplicate vertex
  std::vector<int> uv_index_of_new;          // uv index of vertices appended by splitting
  bool all_uv = want_uv, all_n = want_n;
  for (const auto& s : shapes) {
    const auto& idx = s.mesh.indices;
    if (idx.size() % 3 != 0) throw Error("OBJ '" + path + "': shape '" + s.name + "' did not triangulate");
    for (size_t c = 0; c < idx.size(); c += 3) {
      Eigen::Vector3i f;
      for (int k = 0; k < 3; ++k) {
        const auto& ix = idx[c + k];
        if (ix.vertex_index < 0 || static_cast<size_t>(ix.vertex_index) >= nv)
          throw Error("OBJ '" + path + "': face references vertex " + std::to_string(ix.vertex_index + 1) + " of " +
                      std::to_string(nv));
        int v = ix.vertex_index;
        if (want_uv) {
          if (ix.texcoord_index < 0) {
            all_uv = false;
          } else if (uv_of[v] < 0 || uv_of[v] == ix.texcoord_index) {
            uv_of[v] = ix.texcoord_index;
          } else {
            auto key = std::make_pair(v, ix.texcoord_index);
            auto it = split.find(key);
            if (it == split.end()) {
              it = split.emplace(key, static_cast<int>(nv + uv_index_of_new.size())).first;
              uv_index_of_new.push_back(ix.texcoord_index);
            }
            v = it->second;
          }
        }
        if (want_n) {
          const int orig = ix.vertex_index;
          if (ix.normal_index < 0) all_n = false;
          else if (n_of[orig] < 0) n_of[orig] = ix.normal_index;
        }
        f[k] = v;
      }
      mesh.faces.push_back(f);
    }
  }
  // Duplicates copy the original's position, colour and normal.
  std::vector<int> origin(nv + uv_index_of_new.size());
  for (size_t v = 0; v < nv; ++v) origin[v] = static_cast<int>(v);
  for (const auto& [key, dup] : split) origin[dup] = key.first;
  for (size_t d = nv; d < origin.size(); ++d) {
    mesh.vertices.push_back(mesh.vertices[origin[d]]);
    if (!mesh.colors.empty()) mesh.colors.push_back(mesh.colors[origin[d]]);
  }
  auto uv_at = [&](int t) { return Eigen::Vector2f(attrib.texcoords[2 * t], attrib.texcoords[2 * t + 1]); };
  if (all_uv) {
    mesh.uvs.assign(mesh.vertices.size(), Eigen::Vector2f::Zero());
    for (size_t v = 0; v < nv; ++v)
      if (uv_of[v] >= 0) mesh.uvs[v] = uv_at(uv_of[v]);
    for (size_t d = nv; d < origin.size(); ++d) mesh.uvs[d] = uv_at(uv_index_of_new[d - nv]);
  }
  if (all_n) {
    mesh.normals.assign(mesh.vertices.size(), Eigen::Vector3d::Zero());
    for (size_t d = 0; d < origin.size(); ++d) {
      const int t = n_of[origin[d]];
      if (t >= 0) mesh.normals[d] = {attrib.normals[3 * t], attrib.normals[3 * t + 1], attrib.normals[3 * t + 2]};
    }
  }
  mesh.validate("OBJ '" + path + "'");
  return mesh;
}

TriangleMesh read_mesh(const std::string& path) {
  const std::string ext = extension_of(path);
  TriangleMesh mesh;
  if (ext == ".obj") {
    mesh = read_obj(path);
  } else if (ext == ".ply") {
    require_readable(path);
    mesh = read_ply(path);
  } else {
    throw Error("mesh file '" + path + "': unsupported extension '" + ext + "' (valid: .obj, .ply)");
  }
  // A NaN or Inf vertex would poison every distance, bound and render silently.
  for (size_t v = 0; v < mesh.vertices.size(); ++v)
    if (!mesh.vertices[v].allFinite()) {
      std::ostringstream p;
      p << mesh.vertices[v].transpose();
      throw Error("mesh '" + path + "': vertex " + std::to_string(v) + " is (" + p.str() +
                  "); expected finite coordinates");
    }
  return mesh;
}

// ---------------------------------------------------------------- writers

void write_obj(const std::string& path, const TriangleMesh& mesh) {
  mesh.validate("mesh for '" + path + "'");
  std::string out;
  out.reserve(mesh.num_vertices() * 48 + mesh.num_faces() * 24);
  char buf[160];
  const bool rgb = !mesh.colors.empty(), uv = !mesh.uvs.empty(), nrm = !mesh.normals.empty();
  for (size_t v = 0; v < mesh.num_vertices(); ++v) {
    const auto& p = mesh.vertices[v];
    // 9 significant digits: float precision, what PLY and the nets keep anyway.
    int n = rgb ? std::snprintf(buf, sizeof buf, "v %.9g %.9g %.9g %.6g %.6g %.6g\n", p.x(), p.y(), p.z(),
                                mesh.colors[v].x(), mesh.colors[v].y(), mesh.colors[v].z())
                : std::snprintf(buf, sizeof buf, "v %.9g %.9g %.9g\n", p.x(), p.y(), p.z());
    out.append(buf, n);
  }
  if (uv)
    for (const auto& t : mesh.uvs) out.append(buf, std::snprintf(buf, sizeof buf, "vt %.9g %.9g\n", t.x(), t.y()));
  if (nrm)
    for (const auto& t : mesh.normals)
      out.append(buf, std::snprintf(buf, sizeof buf, "vn %.9g %.9g %.9g\n", t.x(), t.y(), t.z()));
  for (const auto& f : mesh.faces) {
    out += 'f';
    for (int k = 0; k < 3; ++k) {
      const int i = f[k] + 1;
      int n;
      if (uv && nrm) n = std::snprintf(buf, sizeof buf, " %d/%d/%d", i, i, i);
      else if (uv) n = std::snprintf(buf, sizeof buf, " %d/%d", i, i);
      else if (nrm) n = std::snprintf(buf, sizeof buf, " %d//%d", i, i);
      else n = std::snprintf(buf, sizeof buf, " %d", i);
      out.append(buf, n);
    }
    out += '\n';
  }
  write_file_atomically(path, out);
}

std::string ply_bytes(const TriangleMesh& mesh) {
  mesh.validate("mesh for a PLY");
  const bool rgb = !mesh.colors.empty(), uv = !mesh.uvs.empty(), nrm = !mesh.normals.empty();
  const bool labels = !mesh.face_labels.empty();
  std::string out = "ply\nformat binary_little_endian 1.0\ncomment written by rafare\n";
  out += "element vertex " + std::to_string(mesh.num_vertices()) + "\n";
  out += "property float x\nproperty float y\nproperty float z\n";
  if (nrm) out += "property float nx\nproperty float ny\nproperty float nz\n";
  if (uv) out += "property float u\nproperty float v\n";
  if (rgb) out += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  out += "element face " + std::to_string(mesh.num_faces()) + "\n";
  out += "property list uchar int vertex_indices\n";
  if (labels) out += "property uchar label\n";
  out += "end_header\n";
  auto put_f = [&](double x) {
    const float f = static_cast<float>(x);
    out.append(reinterpret_cast<const char*>(&f), 4);
  };
  for (size_t v = 0; v < mesh.num_vertices(); ++v) {
    for (int k = 0; k < 3; ++k) put_f(mesh.vertices[v][k]);
    if (nrm) for (int k = 0; k < 3; ++k) put_f(mesh.normals[v][k]);
    if (uv) for (int k = 0; k < 2; ++k) put_f(mesh.uvs[v][k]);
    if (rgb)
      for (int k = 0; k < 3; ++k) {
        const float c = std::clamp(mesh.colors[v][k], 0.0f, 1.0f);
        out += static_cast<char>(static_cast<uint8_t>(std::lround(c * 255.0f)));
      }
  }
  for (size_t f = 0; f < mesh.num_faces(); ++f) {
    out += static_cast<char>(3);
    for (int k = 0; k < 3; ++k) {
      const int32_t i = mesh.faces[f][k];
      out.append(reinterpret_cast<const char*>(&i), 4);
    }
    if (labels) out += static_cast<char>(mesh.face_labels[f]);
  }
  return out;
}

void write_ply(const std::string& path, const TriangleMesh& mesh) {
  mesh.validate("mesh for '" + path + "'");
  write_file_atomically(path, ply_bytes(mesh));
}

void write_mesh(const std::string& path, const TriangleMesh& mesh) {
  const std::string ext = extension_of(path);
  if (ext == ".obj") return write_obj(path, mesh);
  if (ext == ".ply") return write_ply(path, mesh);
  throw Error("mesh file '" + path + "': cannot write extension '" + ext + "' (valid: .obj, .ply)");
}

}  // namespace rafare::geometry
