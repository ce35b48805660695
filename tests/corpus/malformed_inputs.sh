#!/usr/bin/env bash
# The malformed-input corpus: every kind of file a command reads, broken in
# the ways files break (truncated, lying headers, wrong dtypes and shapes,
# NaN, out-of-range indices, cycles), and bad options. Each case must end
# with a non-zero exit (not a signal), a message naming the file, key or
# value, no C++ backtrace, no sanitizer report, and no output file left.
#
# The files are made here (by /usr/bin/python3 with numpy; the state-dict
# cases need its torch and are skipped without it), so the corpus is a
# generator, not a folder of binaries. ctest runs it (tests/CMakeLists.txt);
# tools/sanitize.sh runs it against a build with -DRAFARE_SANITIZE=ON.
#
# Usage: tests/corpus/malformed_inputs.sh [BIN_DIR] [-v]   (default build/bin)
set -uo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
bin="${1:-$here/../../build/bin}"
verbose="${2:-}"
bin="$(cd "$bin" && pwd)"
src="$(cd "$here/../.." && pwd)"
py=/usr/bin/python3
[[ -x "$bin/rafare" ]] || { echo "malformed_inputs.sh: no rafare in '$bin'"; exit 2; }
# A build without torch (tools/sanitize.sh) has no train and fewer commands:
# the cases of the commands it lacks are skipped.
commands=" $("$bin/rafare" --help 2>&1 | awk '/^  [a-z-]+ /{print $1}' | tr '\n' ' ') "
[[ -x "$bin/train" ]] && commands+="train "
has() { [[ "$commands" == *" $1 "* ]]; }
"$py" -c 'import numpy' 2>/dev/null || { echo "malformed_inputs.sh: $py has no numpy"; exit 77; }
have_torch=0; "$py" -c 'import torch' 2>/dev/null && have_torch=1

w="$(mktemp -d /tmp/rafare_corpus.XXXXXX)"
trap 'rm -rf "$w"' EXIT
cd "$w"

# --- the good inputs the cases start from -----------------------------------
"$bin/rafare" make-dataset --out ds --count 4 --resolution 64 --grid 32 --band 0.08 --points 800 --seed 3 \
  --subdivision 0 >/dev/null 2>&1 || { echo "malformed_inputs.sh: make-dataset failed"; exit 1; }
id=$(ls ds/samples | head -1)
cp ds/samples/$id/mesh.obj good.obj
cp ds/samples/$id/image.png good.png
cp ds/samples/$id/parsing.png good_parsing.png
if has train && has export; then
"$bin/train" --config "$src/configs/quick.yaml" --work-dir run data.root=ds data.resolution=64 data.num_workers=0 \
  model.normals.resolution=64 train.base.max_iters=1 train.base.batch_size=2 train.fine.enabled=false train.normals.enabled=false \
  train.val_period=0 >/dev/null 2>&1 || { echo "malformed_inputs.sh: the tiny training run failed"; exit 1; }
"$bin/rafare" export --checkpoint run --out bundle >/dev/null 2>&1 || { echo "malformed_inputs.sh: export failed"; exit 1; }
fi

export SRC="$src"
"$py" - <<'PY' || { echo "malformed_inputs.sh: making the corpus failed"; exit 1; }
import numpy as np, struct, zlib, os, shutil

def png(path, w, h, depth=8, ctype=2, data=None, lie=None):
    ch = {0: 1, 2: 3, 4: 2, 6: 4}[ctype]
    if data is None:
        data = b"".join(b"\0" + bytes(w * ch * depth // 8) for _ in range(h))
    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xffffffff)
    hw = lie or (w, h)
    raw = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", hw[0], hw[1], depth, ctype, 0, 0, 0))
    raw += chunk(b"IDAT", zlib.compress(data)) + chunk(b"IEND", b"")
    open(path, "wb").write(raw)

good = open("good.png", "rb").read()
open("trunc.png", "wb").write(good[: len(good) // 3])
png("deep16.png", 64, 64, depth=16, ctype=0)
png("one.png", 1, 1)
png("two_channels.png", 64, 64, ctype=4)
png("huge.png", 8, 8, lie=(100000, 100000))
open("text.png", "w").write("this is not an image\n")
open("empty.png", "wb").close()
png("labels_out_of_range.png", 64, 64, ctype=0, data=b"".join(b"\0" + bytes([200] * 64) for _ in range(64)))
png("parsing_small.png", 32, 32, ctype=0)

def npy(path, arr, fortran=False):
    np.save(path, np.asfortranarray(arr) if fortran else arr)

g = np.ones((16, 16, 16), np.float32)
npy("grid_int.npy", g.astype(np.int32))
npy("grid_fortran.npy", g, fortran=True)
raw = open("grid_int.npy", "rb").read()
def with_header(path, header, body):
    h = header.encode()
    pad = 64 - (10 + len(h) + 1) % 64
    h = h + b" " * pad + b"\n"
    open(path, "wb").write(b"\x93NUMPY\x01\x00" + struct.pack("<H", len(h)) + h + body)
with_header("grid_lies.npy", "{'descr': '<f4', 'fortran_order': False, 'shape': (64, 64, 64), }", g.tobytes())
with_header("grid_1e12.npy", "{'descr': '<f4', 'fortran_order': False, 'shape': (10000, 10000, 10000), }", g.tobytes())
with_header("grid_badheader.npy", "{'descr': '<f4', 'fortran_order': False, 'shape': (16, 16, ", g.tobytes())
npy("grid_ok.npy", g)
b = open("grid_ok.npy", "rb").read()
open("grid_trunc.npy", "wb").write(b[: len(b) - 1000])
open("grid_magic.npy", "wb").write(b"NOTNUMPY" + b[8:])
npy("grid_box.npy", np.ones((4, 5, 6), np.float32))
npy("grid_2d.npy", np.ones((16, 16), np.float32))
npy("points_2col.npy", np.zeros((10, 2), np.float32))
npy("points_int.npy", np.zeros((10, 3), np.int64))
npy("lm_67.npy", np.zeros((67, 2), np.float32))
npy("lm_str.npy", np.array(["a", "b"]))

# NPZ: a FaceScape bilinear model for fit-landmarks --model
open("model_text.npz", "w").write("not a zip\n")
np.savez("model_empty.npz", unrelated=np.zeros(3))
np.savez("model_ok_part.npz", id_mean=np.zeros(3))
z = open("model_ok_part.npz", "rb").read()
open("model_trunc.npz", "wb").write(z[: len(z) // 2])

# meshes
obj = open("good.obj").read().splitlines()
v = [l for l in obj if l.startswith("v ")]
f = [l for l in obj if l.startswith("f ")]
open("index_out.obj", "w").write("\n".join(v + f + ["f 1 2 %d" % (len(v) + 5)]) + "\n")
open("index_neg.obj", "w").write("\n".join(v + f + ["f 1 2 -%d" % (len(v) + 5)]) + "\n")
open("nan.obj", "w").write("\n".join(["v nan 0 0"] + v[1:] + f) + "\n")
open("no_faces.obj", "w").write("\n".join(v) + "\n")
open("empty.obj", "w").close()
open("garbage.obj", "w").write("v 1 2\nf a b c\n")
hdr = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n" \
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
body = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<B3i", 3, 0, 1, 2)
open("trunc.ply", "wb").write(hdr.encode() + body[:20])
open("lies.ply", "wb").write(hdr.replace("vertex 3", "vertex 3000").encode() + body)
open("index_out.ply", "wb").write(hdr.encode() + struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<B3i", 3, 0, 1, 7))
open("ascii_bad.ply", "w").write(hdr.replace("binary_little_endian", "ascii") + "0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n")
open("no_vertex.ply", "w").write("ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n")
open("mesh.stl", "w").write("solid x\nendsolid x\n")

# YAML configs
open("cycle_a.yaml", "w").write("_base_: cycle_b.yaml\n")
open("cycle_b.yaml", "w").write("_base_: cycle_a.yaml\n")
open("wrong_type.yaml", "w").write("_base_: %s/configs/quick.yaml\ntrain:\n  base:\n    batch_size: abc\n" % os.environ["SRC"])
open("deep.yaml", "w").write("a: " + "[" * 5000 + "]" * 5000 + "\n")
open("unknown_key.yaml", "w").write("_base_: %s/configs/quick.yaml\ntrain:\n  base:\n    batch_sise: 4\n" % os.environ["SRC"])
open("syntax.yaml", "w").write("train:\n  base: [1, 2\n")
open("missing_base.yaml", "w").write("_base_: nowhere.yaml\n")
open("list_for_scalar.yaml", "w").write("_base_: %s/configs/quick.yaml\ntrain:\n  base:\n    lr: [1, 2]\n" % os.environ["SRC"])

# checkpoints
ck = sorted(os.listdir("run/checkpoints"))[0] if os.path.isdir("run/checkpoints") else None
c = open("run/checkpoints/" + ck, "rb").read() if ck else b"PK" + bytes(2000)
open("ckpt_trunc.pt", "wb").write(c[: len(c) // 2])
open("ckpt_text.pt", "w").write("not a checkpoint\n")

# landmark files
pts = "version: 1\nn_points: 67\n{\n" + "\n".join("%d %d" % (i, i) for i in range(67)) + "\n}\n"
open("lm_67.pts", "w").write(pts)
open("lm_garbage.pts", "w").write("version: 1\nn_points: 68\n{\nhello world\n}\n")
open("lm_nan.txt", "w").write("\n".join("nan 1" for _ in range(68)) + "\n")
open("lm_ok.txt", "w").write("\n".join("%d %d" % (10 + i % 40, 10 + i // 2) for i in range(68)) + "\n")

# dataset folders
def clone(name):
    shutil.copytree("ds", name)
    return name
os.remove(os.path.join(clone("ds_no_split"), "splits", "train.txt"))
d = clone("ds_ghost_id"); open(os.path.join(d, "splits", "train.txt"), "a").write("no_such_sample\n")
d = clone("ds_no_sdf"); first = sorted(os.listdir(os.path.join(d, "samples")))[0]
os.remove(os.path.join(d, "samples", first, "sdf_samples.npy"))
os.remove(os.path.join(clone("ds_no_yaml"), "dataset.yaml"))
d = clone("ds_bad_sdf"); first = sorted(os.listdir(os.path.join(d, "samples")))[0]
np.save(os.path.join(d, "samples", first, "sdf_samples.npy"), np.zeros((10, 7), np.float32))
PY
if (( have_torch )); then
  "$py" - <<'PY' || { echo "malformed_inputs.sh: making the torch cases failed"; exit 1; }
import torch
torch.save({"format": "rafare.checkpoint", "version": 1}, "ckpt_no_modules.pt")
torch.save({"backbone.conv1.weight": torch.zeros(3, 3)}, "sd_wrong_shape.pth")
torch.save({"something.else": torch.zeros(3)}, "sd_missing_keys.pth")
b = open("sd_wrong_shape.pth", "rb").read()
open("sd_trunc.pth", "wb").write(b[: len(b) // 2])
torch.save([1, 2, 3], "sd_list.pth")
PY
fi
if [[ -d bundle ]]; then
  cp -r bundle bundle_no_yaml && rm bundle_no_yaml/model.yaml
  cp -r bundle bundle_bad_base && head -c 100 bundle/base.pth > bundle_bad_base/base.pth
fi

# --- the cases ------------------------------------------------------------------
R="$bin/rafare"
T="$bin/train --config $src/configs/quick.yaml --work-dir $w/train_out data.root=$w/ds data.resolution=64 data.num_workers=0 train.base.batch_size=2 train.fine.enabled=false train.normals.enabled=false"
pass=0 fail=0 skipped=0
# check NAME OUT EXPECT... -- CMD: EXPECT are substrings the output must hold;
# OUT is a path that must not exist afterwards ("-": none).
check() {
  local name="$1" out="$2"; shift 2
  local expects=()
  while [[ "$1" != "--" ]]; do expects+=("$1"); shift; done
  shift
  # The command the case runs: `train`, or the rafare subcommand.
  local cmd="$*" need
  if [[ "$cmd" == *"/train "* ]]; then need=train; else need=$(sed -E 's/.*\/rafare (--threads [^ ]+ )?([a-z-]+).*/\2/' <<<"$cmd"); fi
  if [[ "$need" == frobnicate ]]; then :; elif ! has "$need" || { [[ "$cmd" == *bundle* || "$cmd" == *"--resume"* || "$cmd" == *"--load-from"* ]] && ! has train; }; then
    skip "$name" "no '$need' in this build"; return
  fi
  local log="$w/logs/$name.log"
  mkdir -p "$w/logs"
  [[ "$out" != "-" ]] && rm -rf "$out"
  ( eval "$*" ) >"$log" 2>&1
  local rc=$? why=""
  if (( rc == 0 )); then why="exit 0"
  elif (( rc >= 128 )); then why="killed by signal $((rc - 128))"
  elif (( rc == 127 )); then why="command not found"
  fi
  for e in "${expects[@]}"; do grep -qF -- "$e" "$log" || why+="${why:+; }no '$e' in the message"; done
  grep -qE 'frame #[0-9]|terminate called|Segmentation fault|Aborted|AddressSanitizer|LeakSanitizer|runtime error:|Exception raised from' "$log" &&
    why+="${why:+; }a backtrace or sanitizer report"
  [[ "$out" != "-" && -e "$out" ]] && why+="${why:+; }'$out' was left behind"
  if [[ -z "$why" ]]; then
    pass=$((pass + 1)); [[ -n "$verbose" ]] && printf 'ok    %-28s %s\n' "$name" "$(grep -m1 -i 'error' "$log" | cut -c1-150)"
  else
    fail=$((fail + 1)); printf 'FAIL  %-28s %s (rc %d)\n' "$name" "$why" "$rc"; sed 's/^/      | /' "$log" | head -8
  fi
}
skip() { skipped=$((skipped + 1)); [[ -n "$verbose" ]] && echo "skip  $1 ($2)"; }

# PNG
check png_truncated o1.obj trunc.png -- $R reconstruct --model bundle --image trunc.png --parsing good_parsing.png --out o1.obj
check png_16bit_parsing o2.obj deep16.png -- $R reconstruct --model bundle --image good.png --parsing deep16.png --out o2.obj
check png_1x1 o3.obj one.png -- $R reconstruct --model bundle --image one.png --parsing good_parsing.png --out o3.obj
check png_two_channels o4.obj two_channels.png -- $R reconstruct --model bundle --image good.png --parsing two_channels.png --out o4.obj
check png_100000_square o5.obj huge.png -- $R reconstruct --model bundle --image huge.png --parsing good_parsing.png --out o5.obj
check png_text o6.obj text.png -- $R reconstruct --model bundle --image text.png --parsing good_parsing.png --out o6.obj
check png_empty o7.obj empty.png -- $R reconstruct --model bundle --image empty.png --parsing good_parsing.png --out o7.obj
check png_labels_out_of_range o8.obj labels_out_of_range.png -- $R reconstruct --model bundle --image good.png --parsing labels_out_of_range.png --out o8.obj
check png_parsing_size o9.obj parsing_small.png -- $R reconstruct --model bundle --image good.png --parsing parsing_small.png --out o9.obj
check png_texture_truncated r1 trunc.png -- $R render --mesh good.obj --texture trunc.png --resolution 32 --out r1
check png_landmark_image f0.obj trunc.png -- $R fit-landmarks --landmarks lm_nan.txt --image trunc.png --out f0.obj
# NPY
check npy_int_grid m1.ply grid_int.npy -- $R mesh --grid grid_int.npy --out m1.ply
check npy_fortran m2.ply grid_fortran.npy -- $R mesh --grid grid_fortran.npy --out m2.ply
check npy_header_lies m3.ply grid_lies.npy -- $R mesh --grid grid_lies.npy --out m3.ply
check npy_1e12_elements m4.ply grid_1e12.npy -- $R mesh --grid grid_1e12.npy --out m4.ply
check npy_bad_header m5.ply grid_badheader.npy -- $R mesh --grid grid_badheader.npy --out m5.ply
check npy_truncated m6.ply grid_trunc.npy -- $R mesh --grid grid_trunc.npy --out m6.ply
check npy_bad_magic m7.ply grid_magic.npy -- $R mesh --grid grid_magic.npy --out m7.ply
check npy_grid_not_cubic m8.ply grid_box.npy -- $R mesh --grid grid_box.npy --out m8.ply
check npy_grid_2d m9.ply grid_2d.npy -- $R mesh --grid grid_2d.npy --out m9.ply
check npy_missing m10.ply none.npy -- $R mesh --grid none.npy --out m10.ply
check npy_points_2_columns s1.npy points_2col.npy -- $R sdf --mesh good.obj --points points_2col.npy --out s1.npy
check npy_points_int64 s2.npy points_int.npy -- $R sdf --mesh good.obj --points points_int.npy --out s2.npy
check npy_landmarks_67 f1.obj lm_67.npy -- $R fit-landmarks --landmarks lm_67.npy --size 64 --out f1.obj
check npy_landmarks_strings f2.obj lm_str.npy -- $R fit-landmarks --landmarks lm_str.npy --size 64 --out f2.obj
# NPZ
check npz_not_a_zip f3.obj model_text.npz -- $R fit-landmarks --landmarks lm_ok.txt --size 64 --model model_text.npz --out f3.obj
check npz_missing_arrays f4.obj model_empty.npz -- $R fit-landmarks --landmarks lm_ok.txt --size 64 --model model_empty.npz --out f4.obj
check npz_truncated f5.obj model_trunc.npz -- $R fit-landmarks --landmarks lm_ok.txt --size 64 --model model_trunc.npz --out f5.obj
check npz_partial_model f6.obj model_ok_part.npz -- $R fit-landmarks --landmarks lm_ok.txt --size 64 --model model_ok_part.npz --out f6.obj
# The same files as synthesize's face model: refused before any host is read.
check synth_npz_not_a_zip s1 model_text.npz -- $R synthesize --hosts . --landmarks . --textures . --host-parsing . --model model_text.npz --out s1
check synth_npz_missing_arrays s2 model_empty.npz shape_bm_core -- $R synthesize --hosts . --landmarks . --textures . --host-parsing . --model model_empty.npz --out s2
check synth_npz_truncated s3 model_trunc.npz -- $R synthesize --hosts . --landmarks . --textures . --host-parsing . --model model_trunc.npz --out s3
check synth_model_kind s4 flame.pkl "expected embedded or a FaceScape" -- $R synthesize --hosts . --landmarks . --textures . --host-parsing . --model flame.pkl --out s4
# OBJ / PLY
check obj_index_out_of_range s3.npy index_out.obj -- $R sdf --mesh index_out.obj --grid 8 --out s3.npy
check obj_negative_index s4.npy index_neg.obj -- $R sdf --mesh index_neg.obj --grid 8 --out s4.npy
check obj_nan_vertex s5.npy nan.obj -- $R sdf --mesh nan.obj --grid 8 --out s5.npy
check obj_no_faces s6.npy no_faces.obj -- $R sdf --mesh no_faces.obj --grid 8 --out s6.npy
check obj_empty r2 empty.obj -- $R render --mesh empty.obj --resolution 32 --out r2
check obj_garbage r3 garbage.obj -- $R render --mesh garbage.obj --resolution 32 --out r3
check ply_truncated_binary s7.npy trunc.ply -- $R sdf --mesh trunc.ply --grid 8 --out s7.npy
check ply_header_lies s8.npy lies.ply -- $R sdf --mesh lies.ply --grid 8 --out s8.npy
check ply_index_out_of_range r4 index_out.ply -- $R render --mesh index_out.ply --resolution 32 --out r4
check ply_ascii_bad_number s9.npy ascii_bad.ply -- $R sdf --mesh ascii_bad.ply --grid 8 --out s9.npy
check ply_no_vertices s10.npy no_vertex.ply -- $R sdf --mesh no_vertex.ply --grid 8 --out s10.npy
check mesh_unknown_format s11.npy mesh.stl -- $R sdf --mesh mesh.stl --grid 8 --out s11.npy
check eval_pred_folder_missing ev1 "no_preds" -- $R evaluate --dataset ds --pred no_preds --out ev1 --no-renders --no-heatmaps
# YAML
check yaml_base_cycle - cycle_a.yaml cycle -- $R config --print cycle_a.yaml
check yaml_wrong_type - train.base.batch_size abc -- $R config --print wrong_type.yaml
check yaml_deep_nesting - deep.yaml -- $R config --print deep.yaml
check yaml_unknown_key - train.base.batch_sise -- $R config --print unknown_key.yaml
check yaml_syntax - syntax.yaml -- $R config --print syntax.yaml
check yaml_missing_base - nowhere.yaml -- $R config --print missing_base.yaml
check yaml_list_for_scalar - train.base.lr -- $R config --print list_for_scalar.yaml
check yaml_train_config_missing train_out none.yaml -- $bin/train --config none.yaml
check override_unknown_key train_out train.base.batch_sise -- $T train.base.batch_sise=4
check override_bad_value train_out train.base.batch_size -- $T train.base.batch_size=-3
check override_not_key_value train_out nonsense -- $T nonsense
# checkpoints and state dicts
check ckpt_truncated_export b1 ckpt_trunc.pt "corrupt or truncated" -- $R export --checkpoint ckpt_trunc.pt --out b1
check ckpt_not_a_zip_export b2 ckpt_text.pt -- $R export --checkpoint ckpt_text.pt --out b2
check ckpt_truncated_resume train_out ckpt_trunc.pt -- $T train.base.max_iters=2 --resume ckpt_trunc.pt
check ckpt_truncated_load_from train_out ckpt_trunc.pt -- $T train.base.max_iters=2 --load-from ckpt_trunc.pt
check ckpt_other_architecture train_out "shape" -- $T train.base.max_iters=2 model.base.stem_channels=8 --load-from run
check bundle_no_config o10.obj bundle_no_yaml -- $R reconstruct --model bundle_no_yaml --image good.png --parsing good_parsing.png --out o10.obj
check bundle_corrupt_weights o11.obj base.pth -- $R reconstruct --model bundle_bad_base --image good.png --parsing good_parsing.png --out o11.obj
if (( have_torch )); then
  check ckpt_no_modules b3 ckpt_no_modules.pt -- $R export --checkpoint ckpt_no_modules.pt --out b3
  check sd_wrong_shape i1.pt sd_wrong_shape.pth backbone.conv1.weight -- $R import --state-dict sd_wrong_shape.pth --map rafare --out i1.pt
  check sd_missing_keys i2.pt sd_missing_keys.pth -- $R import --state-dict sd_missing_keys.pth --map rafare --out i2.pt
  check sd_truncated i3.pt sd_trunc.pth -- $R import --state-dict sd_trunc.pth --map rafare --out i3.pt
  check sd_not_a_dict i4.pt sd_list.pth -- $R import --state-dict sd_list.pth --map rafare --out i4.pt
else
  for n in ckpt_no_modules sd_wrong_shape sd_missing_keys sd_truncated sd_not_a_dict; do skip $n "no torch in $py"; done
fi
check sd_not_a_zip i5.pt ckpt_text.pt -- $R import --state-dict ckpt_text.pt --map rafare --out i5.pt
check sd_unknown_map i6.pt "--map" -- $R import --state-dict ckpt_text.pt --map resnet --out i6.pt
# landmark files
check landmarks_pts_67 f7.obj lm_67.pts -- $R fit-landmarks --landmarks lm_67.pts --size 64 --out f7.obj
check landmarks_pts_garbage f8.obj lm_garbage.pts -- $R fit-landmarks --landmarks lm_garbage.pts --size 64 --out f8.obj
check landmarks_txt_nan f9.obj lm_nan.txt -- $R fit-landmarks --landmarks lm_nan.txt --size 64 --out f9.obj
check landmarks_missing f10.obj none.pts -- $R fit-landmarks --landmarks none.pts --size 64 --out f10.obj
# dataset folders
check dataset_no_split_file - train.txt -- $R check-dataset ds_no_split
check dataset_id_without_folder - no_such_sample -- $R check-dataset ds_ghost_id
check dataset_no_sdf_samples - sdf_samples.npy -- $R check-dataset ds_no_sdf
check dataset_no_yaml - ds_no_yaml -- $R dataset-info ds_no_yaml
check dataset_bad_sdf_shape - sdf_samples.npy -- $R check-dataset ds_bad_sdf
check dataset_missing_root train_out nowhere -- $bin/train --config $src/configs/quick.yaml --work-dir $w/train_out data.root=nowhere
# options
check option_threads_abc - abc -- $R --threads abc dataset-info ds
check option_train_threads_abc train_out abc -- $T --threads abc
check option_render_resolution_0 r5 resolution -- $R render --mesh good.obj --resolution 0 --out r5
check option_reconstruct_resolution_0 o12.obj resolution -- $R reconstruct --model bundle --image good.png --parsing good_parsing.png --resolution 0 --out o12.obj
check option_make_dataset_count_negative mk1 count -- $R make-dataset --out mk1 --count -1
check option_make_dataset_resolution_0 mk2 resolution -- $R make-dataset --out mk2 --count 1 --resolution 0
check option_sdf_grid_0 s12.npy grid -- $R sdf --mesh good.obj --grid 0 --out s12.npy
check option_nproc_0 train_out nproc -- $T --nproc-per-node 0
check option_evaluate_limit_negative ev2 limit -- "mkdir -p preds && $R evaluate --dataset ds --pred preds --out ev2 --limit -1"
check option_unknown_command - frobnicate -- $R frobnicate

total=$((pass + fail))
echo "malformed inputs: $total cases, $pass refused cleanly, $fail not${skipped:+, $skipped skipped}"
# docs/training.md and docs/reliability.md print the count: a case dropped fails here.
if [[ -n "${RAFARE_CORPUS_CASES:-}" ]] && (( total + skipped != RAFARE_CORPUS_CASES )); then
  echo "malformed_inputs.sh: $((total + skipped)) cases, expected $RAFARE_CORPUS_CASES (the figure docs/reliability.md prints)"; exit 1
fi
(( fail == 0 ))
