// `rafare render`: one orthographic render of a mesh in the cube frame at a head
// pose, written as the training-pair files of renderer.h.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "rafare/cli/command.h"
#include "rafare/core/error.h"
#include "rafare/geometry/mesh_io.h"
#include "rafare/render/image_io.h"
#include "rafare/render/pose.h"
#include "rafare/render/renderer.h"

namespace {

int run_render(int argc, char** argv) {
  CLI::App app{"Render a mesh (cube frame, head in [-1,1]^3) with the paper's orthographic camera.\n"
               "Writes image.png, depth.npy, normal_front.png, normal_back.png, parsing.png, mask.png.\n"
               "The mesh is rotated about the cube origin by R = Rz(roll) Rx(pitch) Ry(yaw);\n"
               "yaw +90 turns the face (+z) to +x (image right), pitch +90 turns it down."};
  std::string mesh_path, texture_path, out_dir;
  double yaw = 0, pitch = 0, roll = 0;
  int resolution = 512;
  bool unlit = false;
  app.add_option("--mesh", mesh_path, "mesh file (.obj or .ply)")->required()->check(CLI::ExistingFile);
  app.add_option("--texture", texture_path, "texture image looked up at the mesh's uvs")->check(CLI::ExistingFile);
  app.add_option("--yaw", yaw, "degrees about +y")->default_val(0.0);
  app.add_option("--pitch", pitch, "degrees about +x")->default_val(0.0);
  app.add_option("--roll", roll, "degrees about +z")->default_val(0.0);
  app.add_option("--resolution", resolution, "image width = height, pixels")->default_val(512)->check(CLI::Range(2, 32768));
  app.add_option("--out", out_dir, "output directory (created)")->required();
  app.add_flag("--unlit", unlit, "write the albedo without lighting");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }

  rafare::geometry::TriangleMesh loaded = rafare::geometry::read_mesh(mesh_path);
  if (loaded.faces.empty()) throw rafare::Error("mesh '" + mesh_path + "' has no faces: nothing to render");
  const rafare::geometry::TriangleMesh mesh =
      rafare::render::rotated(std::move(loaded), rafare::render::head_rotation(yaw, pitch, roll));
  rafare::render::RenderOptions opt;
  if (!texture_path.empty()) {
    cv::Mat tex = rafare::render::read_image(texture_path, cv::IMREAD_COLOR);
    if (tex.empty()) throw rafare::Error("cannot read texture '" + texture_path + "' (expected an image OpenCV can decode)");
    opt.texture = tex;
  }
  if (unlit) opt.lighting.model = rafare::render::Lighting::Model::kUnlit;
  const auto out = rafare::render::render(mesh, rafare::render::OrthographicCamera(resolution, resolution), opt);
  rafare::render::write_render_outputs(out, out_dir);
  std::printf("rendered %zu faces at %dx%d (yaw %g, pitch %g, roll %g): %d pixels covered -> %s\n", mesh.num_faces(),
              resolution, resolution, yaw, pitch, roll, cv::countNonZero(out.coverage), out_dir.c_str());
  return 0;
}

}  // namespace

RAFARE_COMMAND(render, "render image, depth, normal and parsing maps of a mesh at a head pose", run_render);
