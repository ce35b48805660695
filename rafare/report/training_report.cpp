#include "rafare/report/training_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "rafare/report/html.h"

namespace fs = std::filesystem;

namespace rafare::report {
namespace {

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

std::string hms(double seconds) {
  const auto s = static_cast<long long>(std::llround(std::max(0.0, seconds)));
  char buf[32];
  std::snprintf(buf, sizeof buf, "%02lld:%02lld:%02lld", s / 3600, (s / 60) % 60, s % 60);
  return buf;
}

const char* kStyle = R"css(
body { font: 14px/1.4 system-ui, sans-serif; margin: 1.5em; color: #222; }
h1 { font-size: 1.5em; margin: 0 0 .3em; } h2 { font-size: 1.2em; margin: 1.5em 0 .5em; }
h3 { font-size: 1.05em; margin: 1em 0 .3em; }
table { border-collapse: collapse; } td, th { padding: 2px 8px; border-bottom: 1px solid #ddd; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
.charts { display: flex; flex-wrap: wrap; gap: 12px; }
pre { background: #f6f6f6; padding: 8px; max-height: 30em; overflow: auto; }
#viewer { position: fixed; right: 1em; bottom: 1em; background: #fff; border: 1px solid #888;
          box-shadow: 0 2px 12px rgba(0,0,0,.3); padding: 8px; display: none; z-index: 10; }
#viewer.open { display: block; }
#viewer canvas { display: block; width: 640px; height: 480px; background: #f4f4f4; }
.note { color: #666; }
)css";

// The viewer of one mesh (window.rafareReport.openMesh(key) -> Promise).
const char* kScript = R"js(
(function () {
  'use strict';
  const data = JSON.parse(document.getElementById('report-data').textContent);
  const R = window.rafareReport = { ready: false, frames: 0, meshes: {}, errors: [], kind: 'training' };
  if (!data.viewer) { R.ready = true; return; }
  const panel = document.getElementById('viewer'), canvas = document.getElementById('viewer-canvas');
  const renderer = new THREE.WebGLRenderer({ canvas: canvas, antialias: true });
  renderer.setPixelRatio(1);
  const camera = new THREE.PerspectiveCamera(30, 4 / 3, 0.01, 100);
  const controls = new THREE.OrbitControls(camera, canvas);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xf4f4f4);
  scene.add(new THREE.AmbientLight(0xffffff, 0.45));
  const key = new THREE.DirectionalLight(0xffffff, 0.65);
  key.position.set(0.3, 0.4, 1);
  scene.add(key);
  function draw() {
    const w = canvas.clientWidth, h = canvas.clientHeight;
    if (canvas.width !== w || canvas.height !== h) renderer.setSize(w, h, false);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
    renderer.render(scene, camera);
    R.frames += 1;
  }
  controls.addEventListener('change', draw);
  window.rafareAddMeshes = function (id, meshes) { R.meshes[id] = meshes; };
  function load(k) {
    if (R.meshes[k]) return Promise.resolve();
    return new Promise((resolve, reject) => {
      const s = document.createElement('script');
      s.src = data.scripts[k];
      s.onload = () => (R.meshes[k] ? resolve() : reject(new Error(s.src + ' defined no mesh')));
      s.onerror = () => reject(new Error('cannot load ' + s.src));
      document.head.appendChild(s);
    });
  }
  R.openMesh = function (k) {
    if (!data.scripts[k]) return Promise.reject(new Error('no mesh ' + k));
    panel.classList.add('open');
    return load(k).then(() => {
      for (const o of scene.children.slice())
        if (o.isMesh) { scene.remove(o); o.geometry.dispose(); o.material.dispose(); }
      const bin = atob(R.meshes[k].mesh);
      const bytes = new Uint8Array(bin.length);
      for (let i = 0; i < bin.length; ++i) bytes[i] = bin.charCodeAt(i);
      const g = new THREE.PLYLoader().parse(bytes.buffer);
      g.computeVertexNormals();
      g.computeBoundingSphere();
      // Both sides: validation meshes are open surfaces, wound either way.
      scene.add(new THREE.Mesh(g, new THREE.MeshPhongMaterial({ color: 0xb8b8c0, shininess: 10, side: THREE.DoubleSide })));
      const s = g.boundingSphere;
      controls.target.copy(s.center);
      camera.position.set(s.center.x, s.center.y, s.center.z + 4.2 * s.radius);
      camera.near = s.radius / 20;
      camera.far = s.radius * 40;
      controls.update();
      document.getElementById('viewer-title').textContent = k;
      draw();
      return R.frames;
    });
  };
  document.getElementById('viewer-close').addEventListener('click', () => panel.classList.remove('open'));
  document.querySelectorAll('button[data-mesh]').forEach((b) => {
    b.addEventListener('click', () => R.openMesh(b.dataset.mesh).catch((e) => { R.errors.push(String(e)); console.error(e); }));
  });
  R.ready = true;
})();
)js";

double number_or_nan(const nlohmann::json& j) { return j.is_number() ? j.get<double>() : std::nan(""); }

}  // namespace

TrainingRun read_training_run(const std::string& work_dir) {
  const fs::path dir(work_dir);
  const fs::path jsonl = dir / "logs" / "metrics.jsonl";
  if (!fs::is_regular_file(jsonl))
    throw Error("work dir '" + work_dir + "' has no logs/metrics.jsonl (is it a training run's folder?)");
  TrainingRun run;
  run.work_dir = work_dir;
  run.name = fs::path(work_dir).lexically_normal().filename().string();
  if (run.name.empty() || run.name == ".") run.name = fs::absolute(dir).lexically_normal().parent_path().filename().string();
  if (fs::is_regular_file(dir / "config.yaml")) run.config_yaml = read_file((dir / "config.yaml").string());
  std::ifstream in(jsonl);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    nlohmann::json j = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded() || !j.is_object() || !j.contains("kind")) {
      ++run.skipped_lines;
      continue;
    }
    const std::string kind = j.value("kind", "");
    if (kind == "train") {
      TrainRecord r;
      r.stage = j.value("stage", "");
      r.iter = j.value("iter", int64_t{0});
      r.stage_iter = j.value("stage_iter", r.iter);
      r.stage_max_iters = j.value("stage_max_iters", int64_t{-1});
      r.total_iters = j.value("total_iters", int64_t{-1});
      r.lr = j.contains("lr") ? number_or_nan(j["lr"]) : std::nan("");
      r.seconds_per_iter = j.contains("time") ? number_or_nan(j["time"]) : std::nan("");
      if (j.contains("losses") && j["losses"].is_object())
        for (auto& [k, v] : j["losses"].items()) r.losses[k] = number_or_nan(v);
      run.train.push_back(std::move(r));
    } else if (kind == "val") {
      ValRecord r;
      r.stage = j.value("stage", "");
      r.iter = j.value("iter", int64_t{0});
      if (j.contains("metrics") && j["metrics"].is_object())
        for (auto& [k, v] : j["metrics"].items()) r.metrics[k] = number_or_nan(v);
      run.val.push_back(std::move(r));
    }
  }
  // meshes/<stage>_iter<N>_<id>.ply (what the trainer writes): those of the
  // largest N per stage.
  std::map<std::string, std::pair<long long, std::vector<std::string>>> newest;
  const std::regex name(R"(([A-Za-z0-9]+)_iter([0-9]+)_.+\.ply)");
  if (fs::is_directory(dir / "meshes"))
    for (const auto& e : fs::directory_iterator(dir / "meshes")) {
      std::smatch m;
      const std::string f = e.path().filename().string();
      if (!std::regex_match(f, m, name)) continue;
      auto& [n, files] = newest[m[1].str()];
      const long long it = std::stoll(m[2].str());
      if (it > n || files.empty()) n = it, files.clear();
      if (it == n) files.push_back("meshes/" + f);
    }
  for (auto& [stage, nf] : newest) {
    std::sort(nf.second.begin(), nf.second.end());
    for (const auto& f : nf.second) run.latest_meshes.push_back(f);
  }
  return run;
}

std::string eta_text(const TrainingRun& run) {
  if (run.train.empty()) return "?";
  const TrainRecord& last = run.train.back();
  if (last.total_iters < 0) return "?";
  if (last.iter >= last.total_iters) return "done";
  // The mean time per iteration of the current stage's last (up to 5) records.
  double sum = 0;
  int n = 0;
  for (auto it = run.train.rbegin(); it != run.train.rend() && n < 5 && it->stage == last.stage; ++it)
    if (std::isfinite(it->seconds_per_iter)) sum += it->seconds_per_iter, ++n;
  if (n == 0) return "?";
  const double per = sum / n;
  const int64_t left = last.total_iters - last.iter;
  return "about " + hms(per * static_cast<double>(left)) + " left (" + std::to_string(left) + " iterations at " +
         fmt("%.3g", per) + " s/it)";
}

std::string training_report_html(const std::vector<TrainingRun>& runs, const TrainingReportOptions& options) {
  std::ostringstream o;
  std::string names;
  for (const auto& r : runs) names += (names.empty() ? "" : ", ") + r.name;
  o << "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>rafare training: "
    << html_escape(names) << "</title>\n<style>" << kStyle << "</style>\n";
  if (options.viewer)
    o << "<script src=\"report_files/three.min.js\"></script>\n<script src=\"report_files/OrbitControls.js\"></script>\n"
         "<script src=\"report_files/PLYLoader.js\"></script>\n";
  o << "</head>\n<body>\n<h1>Training: " << html_escape(names) << "</h1>\n";

  // Where each run stands.
  o << "<h2>Runs</h2>\n<table id=\"runs\"><thead><tr><th>run</th><th>stage</th><th>iteration</th><th>s/it</th>"
       "<th>ETA</th><th>last losses</th><th>last validation</th></tr></thead><tbody>\n";
  for (size_t k = 0; k < runs.size(); ++k) {
    const TrainingRun& r = runs[k];
    o << "<tr data-run=\"" << html_escape(r.name) << "\"><td><span style=\"color:" << series_color(k) << "\">&#9632;</span> "
      << html_escape(r.name) << "<br><span class=\"note\">" << html_escape(r.work_dir) << "</span></td>";
    if (r.train.empty()) {
      o << "<td colspan=\"6\" class=\"note\">no training step logged yet</td></tr>\n";
      continue;
    }
    const TrainRecord& last = r.train.back();
    std::string losses, val;
    for (const auto& [name, v] : last.losses) losses += name + " " + fmt("%.4g", v) + " ";
    if (!r.val.empty())
      for (const auto& [name, v] : r.val.back().metrics) val += name + " " + fmt("%.4g", v) + " ";
    o << "<td>" << html_escape(last.stage) << "</td><td class=\"num\">" << last.stage_iter
      << (last.stage_max_iters > 0 ? " / " + std::to_string(last.stage_max_iters) : std::string()) << " (global "
      << last.iter << (last.total_iters > 0 ? " / " + std::to_string(last.total_iters) : std::string())
      << ")</td><td class=\"num\">" << fmt("%.3g", last.seconds_per_iter) << "</td><td>" << html_escape(eta_text(r))
      << "</td><td>" << html_escape(losses) << "</td><td>" << html_escape(val) << "</td></tr>\n";
    if (r.skipped_lines > 0)
      o << "<tr><td colspan=\"7\" class=\"note\">" << r.skipped_lines
        << " line(s) of logs/metrics.jsonl could not be read (a torn last line) and were left out</td></tr>\n";
  }
  o << "</tbody></table>\n";

  // Charts per stage, in the order stages appear.
  std::vector<std::string> stages;
  for (const auto& r : runs)
    for (const auto& t : r.train)
      if (std::find(stages.begin(), stages.end(), t.stage) == stages.end()) stages.push_back(t.stage);
  for (const auto& r : runs)
    for (const auto& v : r.val)
      if (std::find(stages.begin(), stages.end(), v.stage) == stages.end()) stages.push_back(v.stage);
  for (const std::string& stage : stages) {
    o << "<h2>Stage " << html_escape(stage) << "</h2>\n<div class=\"charts\" data-stage=\"" << html_escape(stage) << "\">\n";
    std::set<std::string> loss_keys, val_keys;
    for (const auto& r : runs) {
      for (const auto& t : r.train)
        if (t.stage == stage)
          for (const auto& [k, v] : t.losses) loss_keys.insert(k);
      for (const auto& v : r.val)
        if (v.stage == stage)
          for (const auto& [k, x] : v.metrics) val_keys.insert(k);
    }
    auto train_chart = [&](const std::string& title, const std::string& y_label, bool log_y, auto value) {
      std::vector<ChartSeries> series;
      for (const auto& r : runs) {
        ChartSeries s{r.name, {}, {}};
        for (const auto& t : r.train)
          if (t.stage == stage) s.x.push_back(static_cast<double>(t.stage_iter)), s.y.push_back(value(t));
        series.push_back(std::move(s));
      }
      o << line_chart_svg(series, {title, "iteration of the stage", y_label, 560, 300, log_y});
    };
    for (const std::string& k : loss_keys)
      train_chart(stage + ": " + k, k, true, [&](const TrainRecord& t) {
        const auto it = t.losses.find(k);
        return it == t.losses.end() ? std::nan("") : it->second;
      });
    train_chart(stage + ": learning rate", "LR", false, [](const TrainRecord& t) { return t.lr; });
    for (const std::string& k : val_keys) {
      std::vector<ChartSeries> series;
      for (const auto& r : runs) {
        ChartSeries s{r.name, {}, {}};
        for (const auto& v : r.val)
          if (v.stage == stage && v.metrics.count(k))
            s.x.push_back(static_cast<double>(v.iter)), s.y.push_back(v.metrics.at(k));
        series.push_back(std::move(s));
      }
      o << line_chart_svg(series, {stage + ": validation " + k, "global iteration", k, 560, 300, false});
    }
    o << "</div>\n";
  }

  // Validation meshes and configs.
  o << "<h2>Validation meshes</h2>\n";
  if (!options.viewer) o << "<p class=\"note\">No 3D viewer: " << html_escape(options.viewer_note) << ".</p>\n";
  nlohmann::json scripts = nlohmann::json::object();
  for (size_t k = 0; k < runs.size(); ++k) {
    const TrainingRun& r = runs[k];
    o << "<h3>" << html_escape(r.name) << "</h3>\n<p>";
    if (r.latest_meshes.empty()) o << "<span class=\"note\">none yet</span>";
    for (const auto& m : r.latest_meshes) {
      const std::string key = r.name + "/" + m;
      const auto& ms = k < options.mesh_scripts.size() ? options.mesh_scripts[k] : std::map<std::string, std::string>{};
      const auto it = ms.find(m);
      if (options.viewer && it != ms.end()) {
        scripts[key] = it->second;
        o << "<button data-mesh=\"" << html_escape(key) << "\">" << html_escape(m) << "</button> ";
      } else {
        o << html_escape(m) << " ";
      }
    }
    o << "</p>\n";
  }
  o << "<h2>Configs</h2>\n";
  for (const auto& r : runs)
    o << "<details><summary>" << html_escape(r.name) << ": config.yaml</summary><pre>"
      << html_escape(r.config_yaml.empty() ? "(no config.yaml)" : r.config_yaml) << "</pre></details>\n";
  o << "<div id=\"viewer\"><div><b id=\"viewer-title\"></b> <button id=\"viewer-close\">close</button></div>"
       "<canvas id=\"viewer-canvas\" width=\"640\" height=\"480\"></canvas></div>\n";
  std::string json = nlohmann::json{{"viewer", options.viewer}, {"scripts", scripts}}.dump();
  for (size_t p = json.find("</"); p != std::string::npos; p = json.find("</", p + 2)) json.replace(p, 2, "<\\/");
  o << "<script type=\"application/json\" id=\"report-data\">" << json << "</script>\n<script>" << kScript
    << "</script>\n</body>\n</html>\n";
  return o.str();
}

TrainingReportOptions write_training_report(const std::vector<std::string>& work_dirs, const std::string& out_html,
                                            const std::string& three_js_dir) {
  if (work_dirs.empty()) throw Error("a training report needs at least one work dir");
  std::vector<TrainingRun> runs;
  for (const auto& w : work_dirs) runs.push_back(read_training_run(w));
  const fs::path out_dir = fs::path(out_html).parent_path().empty() ? fs::path(".") : fs::path(out_html).parent_path();
  fs::create_directories(out_dir);
  TrainingReportOptions options;
  options.viewer_note = copy_viewer_scripts(three_js_dir, (out_dir / "report_files").string());
  options.viewer = options.viewer_note.empty();
  options.mesh_scripts.resize(runs.size());
  if (options.viewer) {
    for (size_t k = 0; k < runs.size(); ++k)
      for (const auto& m : runs[k].latest_meshes) {
        const std::string key = runs[k].name + "/" + m;
        std::string file = key;
        for (char& c : file)
          if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '.') c = '_';
        const std::string rel = "report_files/meshes/" + std::to_string(k) + "_" + file + ".js";
        fs::create_directories(out_dir / "report_files" / "meshes");
        const std::string bytes = read_file((fs::path(runs[k].work_dir) / m).string());
        write_file_atomically((out_dir / rel).string(),
                              "// " + key + " for the training report's viewer (base64).\nrafareAddMeshes(" +
                                  nlohmann::json(key).dump() + ", {\"mesh\": \"" + base64(bytes) + "\"});\n");
        options.mesh_scripts[k][m] = rel;
      }
  }
  write_file_atomically(out_html, training_report_html(runs, options));
  return options;
}

}  // namespace rafare::report
