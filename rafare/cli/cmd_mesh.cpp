// `rafare mesh`: the iso-surface of an SDF grid (NPY float32 [R,R,R], grid.h's
// cube frame) as a mesh file, by the crack-free marching cubes of
// rafare/geometry/marching_cubes.h.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <string>

#include "rafare/cli/command.h"
#include "rafare/core/error.h"
#include "rafare/geometry/grid.h"
#include "rafare/geometry/marching_cubes.h"
#include "rafare/geometry/mesh_io.h"

namespace {

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

int run_mesh(int argc, char** argv) {
  CLI::App app{"Extracts the level set of an SDF grid (positive outside) as a closed, outward-oriented mesh.",
               argv[0]};
  std::string grid_path, out_path;
  float level = 0.f;
  bool largest = false;
  app.add_option("--grid", grid_path, "SDF grid, NPY float32 [R,R,R], node [i,j,k] at -1 + 2[i,j,k]/R")->required();
  app.add_option("--level", level, "iso value; values < level are inside")->capture_default_str();
  app.add_option("--out", out_path, "output mesh, .ply or .obj")->required();
  app.add_flag("--largest-component", largest, "keep only the connected component with the most faces");
  CLI11_PARSE(app, argc, argv);

  // Checked before the (possibly large) grid is read, so a typo fails at once.
  if (!ends_with(out_path, ".ply") && !ends_with(out_path, ".obj"))
    throw rafare::Error("--out '" + out_path + "': expected a file name ending in .ply or .obj");
  const rafare::geometry::Grid grid = rafare::geometry::read_grid(grid_path);
  rafare::geometry::TriangleMesh mesh = rafare::geometry::marching_cubes(grid, level);
  if (mesh.num_faces() == 0)
    std::fprintf(stderr, "rafare mesh: warning: no grid value of %s crosses level %g; writing an empty mesh\n",
                 grid_path.c_str(), level);
  else if (largest)
    mesh = rafare::geometry::largest_connected_component(mesh);
  rafare::geometry::write_mesh(out_path, mesh);
  std::printf("%s: %zu vertices, %zu faces (R = %d, level %g)\n", out_path.c_str(), mesh.num_vertices(),
              mesh.num_faces(), grid.resolution, level);
  return 0;
}

}  // namespace

RAFARE_COMMAND(mesh, "iso-surface of an SDF grid (NPY) by marching cubes, written as .ply or .obj", run_mesh);
