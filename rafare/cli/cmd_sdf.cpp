// `rafare sdf`: exact signed distance of a mesh (positive outside, FACTS.md)
// at given points or on the dense R^3 grid over [-1,1)^3.
#include <CLI/CLI.hpp>

#include <cstdio>

#include "rafare/cli/command.h"
#include "rafare/core/error.h"
#include "rafare/core/npy.h"
#include "rafare/geometry/mesh_io.h"
#include "rafare/geometry/signed_distance.h"

namespace {

int run_sdf(int argc, char** argv) {
  CLI::App app("Signed distance of a mesh (positive outside, negative inside; angle-weighted pseudo-normal sign).\n"
               "  rafare sdf --mesh M.obj --points P.npy --out D.npy   (P float32 [N,3] -> D float32 [N])\n"
               "  rafare sdf --mesh M.obj --grid R --out G.npy         (G float32 [R,R,R], node i at -1 + 2i/R)",
               argv[0]);
  std::string mesh_path, points_path, out_path;
  int resolution = 0;
  app.add_option("--mesh", mesh_path, "mesh file (.obj or .ply) in the cube frame")->required();
  auto* points = app.add_option("--points", points_path, "query points, NPY float32 [N,3]");
  auto* grid = app.add_option("--grid", resolution, "dense grid resolution R (2..2048)");
  points->excludes(grid);
  grid->excludes(points);
  app.add_option("--out", out_path, "output NPY file")->required();
  std::string sign = "pseudo-normal";
  app.add_option("--sign", sign,
                 "sign rule: pseudo-normal (closed or open face meshes) or winding-number (closed but messy: "
                 "overlapping shells, small holes)")
      ->check(CLI::IsMember({"pseudo-normal", "winding-number"}));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (points_path.empty() && resolution == 0)
    throw rafare::Error("rafare sdf: give either --points P.npy or --grid R");

  const auto mesh = rafare::geometry::read_mesh(mesh_path);
  if (mesh.faces.empty()) throw rafare::Error("mesh '" + mesh_path + "' has no faces");
  const rafare::geometry::SignedDistance sdf(mesh, sign == "winding-number"
                                                        ? rafare::geometry::SignRule::kWindingNumber
                                                        : rafare::geometry::SignRule::kPseudoNormal);
  if (!points_path.empty()) {
    std::vector<int64_t> shape;
    const std::vector<float> p = rafare::read_npy_as<float>(points_path, &shape, {-1, 3});
    const auto n = static_cast<size_t>(shape[0]);
    std::vector<float> d(n);
    sdf.query(p.data(), n, d.data());
    rafare::write_npy<float>(out_path, d, {static_cast<int64_t>(n)});
    std::printf("%s: %zu distances of %s (%zu faces)\n", out_path.c_str(), n, mesh_path.c_str(), mesh.num_faces());
  } else {
    if (resolution < 2 || resolution > 2048)
      throw rafare::Error("rafare sdf: --grid " + std::to_string(resolution) + " (expected 2..2048)");
    const rafare::geometry::Grid g = sdf.dense_grid(resolution);
    rafare::geometry::write_grid(out_path, g);
    std::printf("%s: %d^3 grid of %s (%zu faces)\n", out_path.c_str(), resolution, mesh_path.c_str(),
                mesh.num_faces());
  }
  return 0;
}

}  // namespace

RAFARE_COMMAND(sdf, "signed distance of a mesh at points or on a dense grid", run_sdf);
