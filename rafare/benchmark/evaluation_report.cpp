#include "rafare/benchmark/evaluation_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "rafare/geometry/mesh_io.h"
#include "rafare/report/html.h"

namespace fs = std::filesystem;

namespace rafare::benchmark {

using report::base64;
using report::html_escape;

namespace {

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

const char* kStyle = R"css(
body { font: 14px/1.4 system-ui, sans-serif; margin: 1.5em; color: #222; }
h1 { font-size: 1.5em; margin: 0 0 .3em; } h2 { font-size: 1.2em; margin: 1.5em 0 .5em; }
table { border-collapse: collapse; } td, th { padding: 2px 6px; border-bottom: 1px solid #ddd; }
table.summary td { text-align: right; } table.summary caption { text-align: left; font-weight: 600; padding: 4px 0; }
#images img { width: 128px; height: 128px; display: block; image-rendering: auto; }
#images td.num { text-align: right; font-variant-numeric: tabular-nums; }
#images th[data-sort] { cursor: pointer; text-decoration: underline dotted; }
#images th.sorted::after { content: " \25B2"; } #images th.sorted.desc::after { content: " \25BC"; }
td.failed { color: #a00; }
#viewer { position: fixed; right: 1em; bottom: 1em; background: #fff; border: 1px solid #888;
          box-shadow: 0 2px 12px rgba(0,0,0,.3); padding: 8px; display: none; z-index: 10; }
#viewer.open { display: block; }
#viewer canvas { display: block; width: 880px; height: 440px; background: #f4f4f4; }
#viewer .bar { display: flex; gap: .6em; align-items: center; margin-bottom: 6px; }
.legend { display: inline-block; width: 120px; height: 10px; vertical-align: middle;
          background: linear-gradient(to right, #00008f, #0000ff, #00ffff, #ffff00, #ff0000, #800000); }
.note { color: #666; }
)css";

// The page's behaviour: sorting, the viewer. three.js r111 globals (THREE,
// THREE.OrbitControls, THREE.PLYLoader) when the viewer is on.
const char* kScript = R"js(
(function () {
  'use strict';
  const data = JSON.parse(document.getElementById('report-data').textContent);
  const R = window.rafareReport = { ready: false, frames: 0, meshes: {}, errors: [] };
  const tbody = document.querySelector('#images tbody');

  // --- sorting: by yaw, or a method's CD / MNE / CR; failures last ---
  R.sort = function (key, method, descending) {
    const attr = method === undefined || method === null ? key : key + '-' + method;
    const rows = Array.from(tbody.rows);
    const value = (tr) => {
      const v = tr.dataset[attr.replace(/-(\d+)$/, '$1')];
      return v === undefined || v === '' ? NaN : Number(v);
    };
    rows.sort((a, b) => {
      const x = value(a), y = value(b);
      if (isNaN(x) && isNaN(y)) return 0;
      if (isNaN(x)) return 1;
      if (isNaN(y)) return -1;
      return descending ? y - x : x - y;
    });
    rows.forEach((tr) => tbody.appendChild(tr));
    document.querySelectorAll('#images th[data-sort]').forEach((th) => {
      const thMethod = th.dataset.method === undefined ? null : Number(th.dataset.method);
      const on = th.dataset.sort === key && thMethod === (method === undefined ? null : method);
      th.classList.toggle('sorted', on);
      th.classList.toggle('desc', on && !!descending);
    });
    return rows.map((tr) => tr.dataset.id);
  };
  document.querySelectorAll('#images th[data-sort]').forEach((th) => {
    th.addEventListener('click', () => {
      const again = th.classList.contains('sorted') && !th.classList.contains('desc');
      R.sort(th.dataset.sort, th.dataset.method === undefined ? null : Number(th.dataset.method), again);
    });
  });

  // --- the viewer ---
  const panel = document.getElementById('viewer');
  if (!data.viewer) {
    R.ready = true;
    return;
  }
  const canvas = document.getElementById('viewer-canvas');
  const renderer = new THREE.WebGLRenderer({ canvas: canvas, antialias: true });
  renderer.setPixelRatio(1);
  const camera = new THREE.PerspectiveCamera(30, 1, 1, 10000);
  const controls = new THREE.OrbitControls(camera, canvas);
  const scenes = { gt: new THREE.Scene(), pred: new THREE.Scene(), both: new THREE.Scene() };
  let mode = 'side', current = null;

  function lit(scene) {
    scene.background = new THREE.Color(0xf4f4f4);
    scene.add(new THREE.AmbientLight(0xffffff, 0.45));
    const key = new THREE.DirectionalLight(0xffffff, 0.65);
    key.position.set(0.3, 0.4, 1);
    scene.add(key);
    return scene;
  }
  Object.values(scenes).forEach(lit);

  function geometryOf(b64) {
    const bin = atob(b64);
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; ++i) bytes[i] = bin.charCodeAt(i);
    const g = new THREE.PLYLoader().parse(bytes.buffer);
    g.computeVertexNormals();
    return g;
  }

  function draw() {
    const w = canvas.clientWidth, h = canvas.clientHeight;
    if (canvas.width !== w || canvas.height !== h) renderer.setSize(w, h, false);
    renderer.setScissorTest(true);
    if (mode === 'side') {
      camera.aspect = (w / 2) / h;
      camera.updateProjectionMatrix();
      for (const [scene, x] of [[scenes.pred, 0], [scenes.gt, w / 2]]) {
        renderer.setViewport(x, 0, w / 2, h);
        renderer.setScissor(x, 0, w / 2, h);
        renderer.render(scene, camera);
      }
    } else {
      camera.aspect = w / h;
      camera.updateProjectionMatrix();
      renderer.setViewport(0, 0, w, h);
      renderer.setScissor(0, 0, w, h);
      renderer.render(scenes.both, camera);
    }
    R.frames += 1;
  }
  controls.addEventListener('change', draw);

  function clear(scene) {
    for (const o of scene.children.slice())
      if (o.isMesh) { scene.remove(o); o.geometry.dispose(); o.material.dispose(); }
  }

  function show(id, method) {
    const m = R.meshes[id];
    const name = data.methods[method];
    if (!m.predictions[name]) throw new Error('no mesh of ' + name + ' for ' + id + ' (its evaluation failed)');
    Object.values(scenes).forEach(clear);
    const gtGeometry = geometryOf(m.ground_truth), predGeometry = geometryOf(m.predictions[name]);
    const gtMaterial = () => new THREE.MeshPhongMaterial({ color: 0xb8b8c0, shininess: 10, side: THREE.DoubleSide });
    const predMaterial = () => new THREE.MeshPhongMaterial({ vertexColors: THREE.VertexColors, shininess: 10, side: THREE.DoubleSide });
    scenes.gt.add(new THREE.Mesh(gtGeometry, gtMaterial()));
    scenes.pred.add(new THREE.Mesh(predGeometry, predMaterial()));
    const ghost = new THREE.MeshPhongMaterial({ color: 0x8090a0, transparent: true, opacity: 0.35, depthWrite: false, side: THREE.DoubleSide });
    scenes.both.add(new THREE.Mesh(predGeometry, predMaterial()));
    scenes.both.add(new THREE.Mesh(gtGeometry, ghost));
    gtGeometry.computeBoundingSphere();
    const s = gtGeometry.boundingSphere;
    controls.target.copy(s.center);
    camera.position.set(s.center.x, s.center.y, s.center.z + 4.2 * s.radius);
    camera.near = s.radius / 20;
    camera.far = s.radius * 40;
    controls.update();
    document.getElementById('viewer-title').textContent =
      id + ': ' + name + ' (heatmap, 0 to ' + data.heat_max + ' mm) | ground truth';
    current = { id: id, method: method };
    draw();
  }

  function loadMeshes(id) {
    if (R.meshes[id]) return Promise.resolve();
    return new Promise((resolve, reject) => {
      const s = document.createElement('script');
      s.src = 'report_files/meshes/' + encodeURIComponent(id) + '.js';
      s.onload = () => (R.meshes[id] ? resolve() : reject(new Error(s.src + ' defined no meshes')));
      s.onerror = () => reject(new Error('cannot load ' + s.src));
      document.head.appendChild(s);
    });
  }
  window.rafareAddMeshes = function (id, meshes) { R.meshes[id] = meshes; };

  // Opens image `row` (its index in data.images) with method `method`.
  R.openViewer = function (row, method) {
    const image = data.images[row];
    if (!image || !image.meshes) return Promise.reject(new Error('no 3D meshes for row ' + row));
    panel.classList.add('open');
    document.getElementById('viewer-method').value = String(method || 0);
    return loadMeshes(image.id).then(() => { show(image.id, method || 0); return R.frames; });
  };
  R.setMode = function (m) { mode = m; draw(); };
  document.getElementById('viewer-mode').addEventListener('change', (e) => R.setMode(e.target.value));
  document.getElementById('viewer-method').addEventListener('change', (e) => {
    if (current) show(current.id, Number(e.target.value));
  });
  document.getElementById('viewer-close').addEventListener('click', () => panel.classList.remove('open'));
  document.querySelectorAll('button[data-view]').forEach((b) => {
    b.addEventListener('click', () => {
      R.openViewer(Number(b.dataset.view), 0).catch((e) => { R.errors.push(String(e)); console.error(e); });
    });
  });
  R.ready = true;
})();
)js";

std::string img(const std::string& src, const std::string& alt) {
  if (src.empty()) return "<span class=\"note\">-</span>";
  return "<img loading=\"lazy\" src=\"" + html_escape(src) + "\" alt=\"" + html_escape(alt) + "\">";
}

}  // namespace

std::string viewer_mesh_script(const std::string& id, const geometry::TriangleMesh& ground_truth,
                               const std::vector<std::pair<std::string, geometry::TriangleMesh>>& predictions) {
  nlohmann::json preds = nlohmann::json::object();
  for (const auto& [method, mesh] : predictions) preds[method] = base64(geometry::ply_bytes(mesh));
  const nlohmann::json meshes{{"ground_truth", base64(geometry::ply_bytes(ground_truth))}, {"predictions", preds}};
  return "// The meshes of image " + id + " for report.html's viewer (binary PLY, base64).\nrafareAddMeshes(" +
         nlohmann::json(id).dump() + ", " + meshes.dump() + ");\n";
}

std::string bin_plot_svg(const SuiteTable& table, int width, int height) {
  const auto& bins = table.layout.bins;
  const int left = 56, right = 150, top = 16, bottom = 40;
  const double pw = width - left - right, ph = height - top - bottom;
  double top_cd = 0;
  for (const auto& r : table.rows)
    for (const auto& c : r.bins)
      if (c.successes > 0 && std::isfinite(c.cd)) top_cd = std::max(top_cd, c.cd);
  // A round axis top: 1, 2 or 5 x 10^k above the largest value.
  double step = std::pow(10.0, std::floor(std::log10(std::max(top_cd, 1e-3))));
  double axis = step;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * step >= top_cd * 1.05) {
      axis = m * step;
      break;
    }
  auto x_of = [&](size_t b) { return left + (bins.size() == 1 ? pw / 2 : pw * double(b) / double(bins.size() - 1)); };
  auto y_of = [&](double cd) { return top + ph * (1 - cd / axis); };
  std::ostringstream o;
  o << "<svg class=\"bin-plot\" xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width << "\" height=\"" << height
    << "\" viewBox=\"0 0 " << width << ' ' << height << "\" font-family=\"sans-serif\" font-size=\"12\">\n";
  o << "<title>CD by pose bin: " << html_escape(table.layout.title) << "</title>\n";
  for (int k = 0; k <= 4; ++k) {
    const double v = axis * k / 4, y = y_of(v);
    o << "<line x1=\"" << left << "\" x2=\"" << left + pw << "\" y1=\"" << fmt("%.1f", y) << "\" y2=\"" << fmt("%.1f", y)
      << "\" stroke=\"#ddd\"/><text x=\"" << left - 6 << "\" y=\"" << fmt("%.1f", y + 4) << "\" text-anchor=\"end\">"
      << fmt("%.3g", v) << "</text>\n";
  }
  for (size_t b = 0; b < bins.size(); ++b)
    o << "<text x=\"" << fmt("%.1f", x_of(b)) << "\" y=\"" << top + ph + 18 << "\" text-anchor=\"middle\">"
      << html_escape(bins[b]) << "</text>\n";
  o << "<text x=\"14\" y=\"" << fmt("%.1f", top + ph / 2) << "\" transform=\"rotate(-90 14 " << fmt("%.1f", top + ph / 2)
    << ")\" text-anchor=\"middle\">CD / mm</text>\n";
  for (size_t m = 0; m < table.rows.size(); ++m) {
    const SummaryRow& r = table.rows[m];
    std::string points;
    for (size_t b = 0; b < r.bins.size() && b < bins.size(); ++b) {
      if (r.bins[b].successes == 0 || !std::isfinite(r.bins[b].cd)) continue;
      const std::string xy = fmt("%.1f", x_of(b)) + "," + fmt("%.1f", y_of(r.bins[b].cd));
      points += xy + " ";
      o << "<circle class=\"point\" data-method=\"" << html_escape(r.method) << "\" cx=\"" << fmt("%.1f", x_of(b))
        << "\" cy=\"" << fmt("%.1f", y_of(r.bins[b].cd)) << "\" r=\"3.5\" fill=\"" << report::series_color(m) << "\"><title>"
        << html_escape(r.method) << ", " << html_escape(bins[b]) << ": " << fmt("%.2f", r.bins[b].cd)
        << " mm</title></circle>\n";
    }
    if (!points.empty())
      o << "<polyline fill=\"none\" stroke=\"" << report::series_color(m) << "\" stroke-width=\"2\" points=\"" << points << "\"/>\n";
    const double ly = top + 10 + 18.0 * double(m);
    o << "<line x1=\"" << left + pw + 14 << "\" x2=\"" << left + pw + 34 << "\" y1=\"" << fmt("%.1f", ly)
      << "\" y2=\"" << fmt("%.1f", ly) << "\" stroke=\"" << report::series_color(m) << "\" stroke-width=\"2\"/><text x=\""
      << left + pw + 40 << "\" y=\"" << fmt("%.1f", ly + 4) << "\">" << html_escape(r.method) << "</text>\n";
  }
  o << "</svg>\n";
  return o.str();
}

std::string evaluation_report_html(const EvaluationReport& rep) {
  std::map<std::string, size_t> method_index, image_index;
  for (size_t m = 0; m < rep.methods.size(); ++m) method_index[rep.methods[m]] = m;
  for (size_t i = 0; i < rep.images.size(); ++i) image_index[rep.images[i].id] = i;
  // result_of[image][method]
  std::vector<std::vector<const ImageResult*>> result_of(rep.images.size(),
                                                         std::vector<const ImageResult*>(rep.methods.size(), nullptr));
  for (const ImageResult& r : rep.results) {
    const auto m = method_index.find(r.method);
    const auto i = image_index.find(r.id);
    if (m == method_index.end()) throw Error("evaluation report: result of unlisted method '" + r.method + "'");
    if (i == image_index.end()) throw Error("evaluation report: result of unlisted image '" + r.id + "'");
    result_of[i->second][m->second] = &r;
  }

  std::ostringstream o;
  o << "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>rafare evaluation: "
    << html_escape(rep.title) << "</title>\n<style>" << kStyle << "</style>\n";
  if (rep.viewer)
    o << "<script src=\"report_files/three.min.js\"></script>\n<script src=\"report_files/OrbitControls.js\"></script>\n"
         "<script src=\"report_files/PLYLoader.js\"></script>\n";
  o << "</head>\n<body>\n<h1>Evaluation: " << html_escape(rep.title) << "</h1>\n";
  o << "<p class=\"note\">" << rep.images.size() << " images, " << rep.methods.size()
    << " methods. CD (mm) and MNE (rad) lower is better, CR (%) and Succ. higher. Files: results.csv, "
       "summary.{md,tex,csv}, heatmaps/, renders/.</p>\n";

  o << "<h2>Summary</h2>\n";
  for (const SuiteTable& t : rep.tables) o << summary_html(t.rows, t.layout);
  if (!rep.tables.empty()) o << "<h2>CD by pose</h2>\n" << bin_plot_svg(rep.tables.front());

  o << "<h2>Images</h2>\n<p class=\"note\">Click a header to sort (again: descending); heatmaps 0 "
    << "<span class=\"legend\"></span> " << fmt("%g", rep.heat_max) << " mm.";
  if (rep.viewer) o << " <b>3D</b> opens the viewer (drag: orbit, wheel: zoom, right drag: pan).";
  else o << " No 3D viewer: " << html_escape(rep.viewer_note) << ".";
  o << "</p>\n<table id=\"images\">\n<thead><tr><th>id</th><th data-sort=\"yaw\">yaw</th><th>input</th>"
       "<th>ground truth</th>";
  for (size_t m = 0; m < rep.methods.size(); ++m)
    o << "<th>" << html_escape(rep.methods[m]) << "</th><th>heatmap</th><th data-sort=\"cd\" data-method=\"" << m
      << "\">CD</th><th data-sort=\"mne\" data-method=\"" << m << "\">MNE</th><th data-sort=\"cr\" data-method=\"" << m
      << "\">CR</th>";
  o << "</tr></thead>\n<tbody>\n";
  for (size_t i = 0; i < rep.images.size(); ++i) {
    const ReportImage& im = rep.images[i];
    o << "<tr data-id=\"" << html_escape(im.id) << "\" data-yaw=\"" << fmt("%.2f", im.yaw) << "\"";
    for (size_t m = 0; m < rep.methods.size(); ++m) {
      const ImageResult* r = result_of[i][m];
      const bool ok = r && r->success;
      o << " data-cd" << m << "=\"" << (ok ? fmt("%.4f", r->cd) : "") << "\" data-mne" << m << "=\""
        << (ok ? fmt("%.5f", r->mne) : "") << "\" data-cr" << m << "=\"" << (ok ? fmt("%.4f", 100 * r->cr) : "") << "\"";
    }
    o << "><td>" << html_escape(im.id);
    if (rep.viewer && im.has_meshes) o << "<br><button data-view=\"" << i << "\">3D</button>";
    o << "</td><td class=\"num\">" << fmt("%.1f", im.yaw) << "&deg;</td><td>" << img(im.panels.input, "input")
      << "</td><td>" << img(im.panels.ground_truth, "ground truth") << "</td>";
    for (size_t m = 0; m < rep.methods.size(); ++m) {
      const ImageResult* r = result_of[i][m];
      const std::string shaded = m < im.panels.shaded.size() ? im.panels.shaded[m] : "";
      const std::string heat = m < im.panels.heat.size() ? im.panels.heat[m] : "";
      o << "<td>" << img(shaded, rep.methods[m]) << "</td><td>" << img(heat, rep.methods[m] + " heatmap") << "</td>";
      if (r && r->success)
        o << "<td class=\"num\" data-method=\"" << m << "\">" << fmt("%.2f", r->cd) << "</td><td class=\"num\">"
          << fmt("%.3f", r->mne) << "</td><td class=\"num\">" << fmt("%.1f", 100 * r->cr) << "</td>";
      else
        o << "<td class=\"failed\" colspan=\"3\" data-method=\"" << m << "\">failed"
          << (r && !r->note.empty() ? ": " + html_escape(r->note) : std::string()) << "</td>";
    }
    o << "</tr>\n";
  }
  o << "</tbody>\n</table>\n";

  o << "<div id=\"viewer\"><div class=\"bar\"><b id=\"viewer-title\"></b><select id=\"viewer-method\">";
  for (size_t m = 0; m < rep.methods.size(); ++m)
    o << "<option value=\"" << m << "\">" << html_escape(rep.methods[m]) << "</option>";
  o << "</select><select id=\"viewer-mode\"><option value=\"side\">side by side</option><option value=\"overlay\">"
       "overlaid</option></select><button id=\"viewer-close\">close</button></div>"
       "<canvas id=\"viewer-canvas\" width=\"880\" height=\"440\"></canvas></div>\n";

  nlohmann::json data{{"title", rep.title}, {"methods", rep.methods}, {"viewer", rep.viewer},
                      {"heat_max", rep.heat_max}, {"images", nlohmann::json::array()}};
  for (const ReportImage& im : rep.images) data["images"].push_back({{"id", im.id}, {"meshes", im.has_meshes}});
  std::string json = data.dump();
  // "</" would end the script element.
  for (size_t p = json.find("</"); p != std::string::npos; p = json.find("</", p + 2)) json.replace(p, 2, "<\\/");
  o << "<script type=\"application/json\" id=\"report-data\">" << json << "</script>\n<script>" << kScript
    << "</script>\n</body>\n</html>\n";
  return o.str();
}

}  // namespace rafare::benchmark
