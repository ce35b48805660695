// Config loading: _base_ inheritance, deep merge, _delete_, overrides, the
// YAML round trip, and the content of every error message.
#include "rafare/core/config.h"

#include <gtest/gtest.h>
#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <functional>

#include "rafare/core/error.h"
#include "tests/expect_error.h"
#include "tests/temp_dir.h"
#include "rafare/core/rafare_schema.h"

namespace fs = std::filesystem;
using namespace rafare;

namespace {

using rafare::testing::TempDir;

Schema test_schema() {
  Schema s;
  s.add_int("model.depth", 4, "number of blocks", Range::between(1, 16))
      .add_float("model.width", 0.5, "width multiplier", Range::greater_than(0))
      .add_string("model.kind", "resnet", "backbone", {"resnet", "vit", "mlp"})
      .add_bool("model.bias", true, "use biases")
      .add_int_list("model.channels", {8, 16}, "channels per stage", Range::at_least(1), Length::at_least(1))
      .add_float_list("train.lr_steps", {0.5, 0.75}, "fractions of training where the lr drops", Range::between(0, 1))
      .add_string_list("train.metrics", {"loss"}, "metrics to log", {"loss", "iou", "chamfer"})
      .add_int_list("train.crop", {0, 0, 0}, "crop box", Range::any(), Length::exactly(3))
      .add_string("train.name", "run", "free-form run label")
      .add_float("opt.lr", 1e-3, "learning rate", Range::greater_than(0))
      .add_int("opt.sched.warmup", 0, "warmup steps", Range::at_least(0))
      .add_float("opt.sched.gamma", 0.1, "decay factor", Range::between(0, 1));
  return s;
}

using rafare::testing::error_of;
using rafare::testing::expect_mentions;

}  // namespace

TEST(Config, EmptyFileGivesSchemaDefaults) {
  TempDir d;
  const std::string f = d.write("configs/base.yaml", "");
  const Config c = load_config(f, test_schema());
  EXPECT_TRUE(c == Config::defaults(test_schema()));
  EXPECT_EQ(c.name(), "base");
  EXPECT_EQ(c.source_path(), f);
  EXPECT_EQ(c.get_int("model.depth"), 4);
  EXPECT_EQ(c.get_string("model.kind"), "resnet");
  EXPECT_EQ(c.origin("model.depth"), "default");
  EXPECT_EQ(c.keys().size(), test_schema().keys().size());
}

TEST(Config, TypedGetters) {
  TempDir d;
  const std::string f = d.write("x.yaml", R"(
model: {depth: 6, width: 2, kind: vit, bias: false, channels: [1, 2, 3]}
train: {lr_steps: [0.25], metrics: [iou, chamfer], crop: [1, 2, 3], name: "hello"}
opt: {lr: 1.5e-4, sched: {warmup: 100, gamma: 0.5}}
)");
  const Config c = load_config(f, test_schema());
  EXPECT_EQ(c.get_int("model.depth"), 6);
  EXPECT_DOUBLE_EQ(c.get_float("model.width"), 2.0);  // an int literal is a valid float
  EXPECT_EQ(c.get_string("model.kind"), "vit");
  EXPECT_FALSE(c.get_bool("model.bias"));
  EXPECT_EQ(c.get_int_list("model.channels"), (std::vector<int64_t>{1, 2, 3}));
  EXPECT_EQ(c.get_float_list("train.lr_steps"), (std::vector<double>{0.25}));
  EXPECT_EQ(c.get_string_list("train.metrics"), (std::vector<std::string>{"iou", "chamfer"}));
  EXPECT_EQ(c.get_string("train.name"), "hello");
  EXPECT_DOUBLE_EQ(c.get_float("opt.lr"), 1.5e-4);
  EXPECT_EQ(c.get_int("opt.sched.warmup"), 100);
  EXPECT_TRUE(c.has("opt.sched.gamma"));
  EXPECT_FALSE(c.has("opt.sched"));  // a section, not a key
  EXPECT_FALSE(c.has("opt.nope"));
  EXPECT_EQ(c.origin("opt.lr"), f);
}

TEST(Config, GetterErrorsNameKeyAndTypes) {
  const Config c = Config::defaults(test_schema());
  expect_mentions(error_of([&] { c.get_float("model.depth"); }), {"model.depth", "int", "not a float"});
  expect_mentions(error_of([&] { c.get_int("model.dpeth"); }), {"model.dpeth", "did you mean 'model.depth'?"});
}

TEST(Config, SingleBase) {
  TempDir d;
  d.write("base.yaml", "model:\n  depth: 8\n  kind: vit\n");
  const std::string child = d.write("child.yaml", "_base_: base.yaml\nmodel:\n  depth: 10\n");
  const Config c = load_config(child, test_schema());
  EXPECT_EQ(c.get_int("model.depth"), 10);
  EXPECT_EQ(c.get_string("model.kind"), "vit");
  EXPECT_DOUBLE_EQ(c.get_float("model.width"), 0.5);
  EXPECT_EQ(c.origin("model.kind"), d.path("base.yaml"));
  EXPECT_EQ(c.origin("model.depth"), child);
  EXPECT_EQ(c.name(), "child");
}

TEST(Config, ListOfBasesMergesInOrderLaterWins) {
  TempDir d;
  d.write("a.yaml", "model: {depth: 2, width: 1.0}\ntrain: {name: from_a}\n");
  d.write("b.yaml", "model: {depth: 3, kind: mlp}\n");
  const std::string child = d.write("child.yaml", "_base_: [a.yaml, b.yaml]\ntrain: {name: from_child}\n");
  const Config c = load_config(child, test_schema());
  EXPECT_EQ(c.get_int("model.depth"), 3);
  EXPECT_DOUBLE_EQ(c.get_float("model.width"), 1.0);
  EXPECT_EQ(c.get_string("model.kind"), "mlp");
  EXPECT_EQ(c.get_string("train.name"), "from_child");

  const std::string reversed = d.write("rev.yaml", "_base_: [b.yaml, a.yaml]\n");
  EXPECT_EQ(load_config(reversed, test_schema()).get_int("model.depth"), 2);
}

TEST(Config, NestedBaseChainsWithRelativeAndAbsolutePaths) {
  TempDir d;
  // exp/child -> ../common/mid -> base/root (relative to common/) ; plus an absolute base.
  d.write("common/base/root.yaml", "model: {depth: 5, kind: vit, width: 3.0}\nopt: {lr: 0.1}\n");
  d.write("common/mid.yaml", "_base_: base/root.yaml\nmodel: {depth: 6}\n");
  const std::string abs = d.write("elsewhere/abs.yaml", "train: {name: absolute}\n");
  const std::string child =
      d.write("exp/child.yaml", "_base_: [../common/mid.yaml, " + abs + "]\nmodel: {kind: mlp}\n");
  const Config c = load_config(child, test_schema());
  EXPECT_EQ(c.get_int("model.depth"), 6);            // mid over root
  EXPECT_EQ(c.get_string("model.kind"), "mlp");      // child over root
  EXPECT_DOUBLE_EQ(c.get_float("model.width"), 3.0);  // root, through mid
  EXPECT_DOUBLE_EQ(c.get_float("opt.lr"), 0.1);
  EXPECT_EQ(c.get_string("train.name"), "absolute");
}

TEST(Config, DiamondBasesAreNotACycle) {
  TempDir d;
  d.write("root.yaml", "model: {depth: 2}\n");
  d.write("l.yaml", "_base_: root.yaml\nmodel: {kind: vit}\n");
  d.write("r.yaml", "_base_: root.yaml\nmodel: {width: 2.0}\n");
  const Config c = load_config(d.write("top.yaml", "_base_: [l.yaml, r.yaml]\n"), test_schema());
  EXPECT_EQ(c.get_int("model.depth"), 2);
  EXPECT_EQ(c.get_string("model.kind"), "vit");
  EXPECT_DOUBLE_EQ(c.get_float("model.width"), 2.0);
}

TEST(Config, DeepMergeKeepsSiblingsOfOverriddenKeys) {
  TempDir d;
  d.write("base.yaml", "opt:\n  lr: 0.01\n  sched:\n    warmup: 50\n    gamma: 0.5\n");
  const Config c = load_config(d.write("c.yaml", "_base_: base.yaml\nopt:\n  sched:\n    gamma: 0.25\n"),
                               test_schema());
  EXPECT_DOUBLE_EQ(c.get_float("opt.lr"), 0.01);
  EXPECT_EQ(c.get_int("opt.sched.warmup"), 50);
  EXPECT_DOUBLE_EQ(c.get_float("opt.sched.gamma"), 0.25);
}

TEST(Config, ListsAreReplacedNotMerged) {
  TempDir d;
  d.write("base.yaml", "model: {channels: [1, 2, 3, 4]}\n");
  const Config c = load_config(d.write("c.yaml", "_base_: base.yaml\nmodel: {channels: [9]}\n"), test_schema());
  EXPECT_EQ(c.get_int_list("model.channels"), (std::vector<int64_t>{9}));
}

TEST(Config, DeleteReplacesTheBaseMapping) {
  TempDir d;
  d.write("base.yaml", "opt:\n  lr: 0.01\n  sched: {warmup: 50, gamma: 0.5}\n");
  const Config c = load_config(
      d.write("c.yaml", "_base_: base.yaml\nopt:\n  sched:\n    _delete_: true\n    gamma: 0.2\n"), test_schema());
  EXPECT_EQ(c.get_int("opt.sched.warmup"), 0);  // dropped: back to the schema default
  EXPECT_EQ(c.origin("opt.sched.warmup"), "default");
  EXPECT_DOUBLE_EQ(c.get_float("opt.sched.gamma"), 0.2);
  EXPECT_DOUBLE_EQ(c.get_float("opt.lr"), 0.01);  // outside the deleted mapping

  const Config whole = load_config(d.write("w.yaml", "_base_: base.yaml\nopt: {_delete_: true}\n"), test_schema());
  EXPECT_DOUBLE_EQ(whole.get_float("opt.lr"), 1e-3);
  EXPECT_EQ(whole.get_int("opt.sched.warmup"), 0);

  const Config keep = load_config(
      d.write("k.yaml", "_base_: base.yaml\nopt: {sched: {_delete_: false, gamma: 0.3}}\n"), test_schema());
  EXPECT_EQ(keep.get_int("opt.sched.warmup"), 50);
  EXPECT_DOUBLE_EQ(keep.get_float("opt.sched.gamma"), 0.3);
}

TEST(Config, OverridesApplyLastAndParseAsYaml) {
  TempDir d;
  d.write("base.yaml", "model: {depth: 8}\nopt: {sched: {warmup: 5}}\n");
  const std::string f = d.write("c.yaml", "_base_: base.yaml\nmodel: {depth: 9}\n");
  const Config c = load_config(f,
                               {"model.depth=12", "model.channels=[1,2,3]", "opt.sched.gamma=0.3",
                                "train.name=hello world", "train.metrics=[iou]", "model.bias=false",
                                "opt.sched={warmup: 7}", "model.depth = 13"},
                               test_schema());
  EXPECT_EQ(c.get_int("model.depth"), 13);  // later override wins; spaces around the key are ok
  EXPECT_EQ(c.get_int_list("model.channels"), (std::vector<int64_t>{1, 2, 3}));
  EXPECT_DOUBLE_EQ(c.get_float("opt.sched.gamma"), 0.3);
  EXPECT_EQ(c.get_string("train.name"), "hello world");
  EXPECT_EQ(c.get_string_list("train.metrics"), (std::vector<std::string>{"iou"}));
  EXPECT_FALSE(c.get_bool("model.bias"));
  EXPECT_EQ(c.get_int("opt.sched.warmup"), 7);
  EXPECT_EQ(c.origin("opt.sched.gamma"), "command-line override 'opt.sched.gamma=0.3'");
  EXPECT_EQ(c.name(), "c");
}

TEST(Config, DumpAndReloadGivesTheSameConfig) {
  TempDir d;
  const std::string f = d.write("c.yaml", R"(
model: {depth: 7, width: 0.1, kind: mlp, bias: false, channels: [3, 1, 4, 1, 5]}
train:
  lr_steps: [0.3333333333333333, 1e-7, 0]
  metrics: []
  crop: [-1, 0, 123456789012]
  name: "tricky: \"quoted\" \\ back\tslash\nnewline # not a comment"
opt: {lr: 2.5e-5, sched: {warmup: 3, gamma: 1}}
)");
  for (const std::string name : {"true", "123", "", "~", "null", "- dash", "[x]", "{y}"}) {
    const Config c = load_config(f, {"train.name=\"" + name + "\""}, test_schema());
    EXPECT_EQ(c.get_string("train.name"), name);
    const std::string dumped = d.write("dump.yaml", c.to_yaml());
    const Config back = load_config(dumped, test_schema());
    EXPECT_TRUE(back == c) << c.to_yaml() << "\nvs\n" << back.to_yaml();
  }
  const Config c = load_config(f, test_schema());
  EXPECT_EQ(c.get_string("train.name"), "tricky: \"quoted\" \\ back\tslash\nnewline # not a comment");
  const std::string yaml = c.to_yaml();
  const Schema schema = test_schema();
  for (const auto& key : schema.keys()) {  // every key appears, defaults included
    const std::string leaf = key.path.substr(key.path.rfind('.') + 1);
    EXPECT_NE(yaml.find(leaf + ": "), std::string::npos) << key.path << " missing in\n" << yaml;
  }

  const std::string saved = d.path("out/config.yaml");
  fs::create_directories(d.path("out"));
  c.save(saved);
  const Config back = load_config(saved, test_schema());
  EXPECT_TRUE(back == c);
  EXPECT_EQ(back.get_float_list("train.lr_steps")[0], 0.3333333333333333);  // bit-exact
  EXPECT_EQ(back.get_float_list("train.lr_steps")[1], 1e-7);
  EXPECT_EQ(back.get_int_list("train.crop")[2], 123456789012);
  EXPECT_EQ(back.to_yaml(), yaml);
  std::ifstream in(saved);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("# number of blocks"), std::string::npos) << text;  // saved with docs
}

// ---- errors: every kind names where, which key, the value and what was expected.

TEST(ConfigErrors, UnknownKeyNamesFileFullPathAndSuggestion) {
  TempDir d;
  const std::string base = d.write("base.yaml", "model:\n  dpeth: 3\n");
  const std::string child = d.write("child.yaml", "_base_: base.yaml\n");
  expect_mentions(error_of([&] { load_config(child, test_schema()); }),
                  {base, "unknown key 'model.dpeth'", "did you mean 'model.depth'?"});

  const std::string section = d.write("s.yaml", "opt:\n  schd:\n    gamma: 0.2\n");
  expect_mentions(error_of([&] { load_config(section, test_schema()); }),
                  {section, "'opt.schd.gamma'", "did you mean 'opt.sched.gamma'?"});

  // The right name in the wrong section.
  const std::string misplaced = d.write("m.yaml", "warmup: 3\n");
  expect_mentions(error_of([&] { load_config(misplaced, test_schema()); }),
                  {misplaced, "unknown key 'warmup'", "did you mean 'opt.sched.warmup'?"});

  // Nothing close: no suggestion.
  const std::string far = d.write("f.yaml", "completely_unrelated_thing: 1\n");
  const std::string msg = error_of([&] { load_config(far, test_schema()); });
  expect_mentions(msg, {"unknown key 'completely_unrelated_thing'"});
  EXPECT_EQ(msg.find("did you mean"), std::string::npos) << msg;

  const std::string nested_base = d.write("nb.yaml", "model:\n  _base_: base.yaml\n");
  expect_mentions(error_of([&] { load_config(nested_base, test_schema()); }),
                  {nested_base, "_base_", "top level", "'model'"});
}

TEST(ConfigErrors, UnknownOverrideKey) {
  TempDir d;
  const std::string f = d.write("c.yaml", "");
  expect_mentions(error_of([&] { load_config(f, {"model.dept=3"}, test_schema()); }),
                  {"command-line override 'model.dept=3'", "unknown key 'model.dept'", "did you mean 'model.depth'?"});
  expect_mentions(error_of([&] { load_config(f, {"model.depth"}, test_schema()); }),
                  {"'model.depth'", "key.path=value"});
  expect_mentions(error_of([&] { load_config(f, {"=3"}, test_schema()); }), {"'=3'", "key.path=value"});
  expect_mentions(error_of([&] { load_config(f, {"model.channels=[1, 2"}, test_schema()); }),
                  {"model.channels=[1, 2", "cannot parse"});
  expect_mentions(error_of([&] { load_config(f, {"opt.sched={warmpu: 1}"}, test_schema()); }),
                  {"unknown key 'opt.sched.warmpu'", "did you mean 'opt.sched.warmup'?"});
}

TEST(ConfigErrors, WrongTypeNamesFileKeyValueAndExpectedType) {
  TempDir d;
  struct Case {
    std::string yaml;
    std::vector<std::string> parts;
  };
  const std::vector<Case> cases = {
      {"model: {depth: abc}", {"'model.depth'", "'abc'", "expected int"}},
      {"model: {depth: \"4\"}", {"'model.depth'", "'4' (string)", "expected int"}},
      {"model: {depth: 4.5}", {"'model.depth'", "'4.5' (float)", "expected int"}},
      {"model: {depth: [4]}", {"'model.depth'", "a list [4]", "expected int"}},
      {"model: {depth: }", {"'model.depth'", "null", "expected int"}},
      {"model: {width: wide}", {"'model.width'", "'wide'", "expected float"}},
      {"model: {bias: yes}", {"'model.bias'", "'yes'", "expected bool"}},
      {"model: {bias: 1}", {"'model.bias'", "'1' (int)", "expected bool"}},
      {"model: {kind: {a: 1}}", {"'model.kind'", "a mapping", "expected string"}},
      {"model: {channels: 8}", {"'model.channels'", "'8'", "expected list of int"}},
      {"model: {channels: [8, x]}", {"'model.channels' element 1", "'x'", "expected list of int"}},
      {"train: {lr_steps: [0.5, [1]]}", {"'train.lr_steps' element 1", "expected list of float"}},
      {"model: 5", {"'model' is a section", "'5'"}},
      {"- just\n- a list", {"top level must be a mapping"}},
      {"model: {depth: 99999999999999999999}", {"'model.depth'", "99999999999999999999", "64-bit"}},
      {"opt: {lr: 1e999}", {"'opt.lr'", "1e999", "finite"}},
      {"opt: {sched: {_delete_: maybe}}", {"opt.sched._delete_", "'maybe'", "expected bool"}},
      {"model: {depth: 3, depth: 4}", {"'model.depth'", "twice"}},
  };
  for (const auto& c : cases) {
    const std::string f = d.write("t.yaml", c.yaml + "\n");
    std::vector<std::string> parts = c.parts;
    parts.push_back(f);
    expect_mentions(error_of([&] { load_config(f, test_schema()); }), parts);
  }
  expect_mentions(error_of([&] { load_config(d.write("e.yaml", ""), {"model.depth=x1"}, test_schema()); }),
                  {"command-line override 'model.depth=x1'", "'model.depth'", "'x1'", "expected int"});
}

TEST(ConfigErrors, OutOfRangeNotAChoiceAndLength) {
  TempDir d;
  struct Case {
    std::string yaml;
    std::vector<std::string> parts;
  };
  const std::vector<Case> cases = {
      {"model: {depth: 0}", {"'model.depth' = 0", "out of range", "[1, 16]"}},
      {"model: {depth: 17}", {"'model.depth' = 17", "[1, 16]"}},
      {"model: {width: 0}", {"'model.width' = 0.0", "> 0"}},
      {"opt: {sched: {gamma: 1.5}}", {"'opt.sched.gamma' = 1.5", "[0, 1]"}},
      {"model: {kind: vti}", {"'model.kind' = \"vti\"", "not one of: resnet, vit, mlp", "did you mean 'vit'?"}},
      {"train: {metrics: [loss, chamfr]}", {"'train.metrics'", "\"chamfr\"", "not one of: loss, iou, chamfer"}},
      {"model: {channels: [4, 0]}", {"'model.channels' = [4, 0]", "element 1", ">= 1"}},
      {"model: {channels: []}", {"'model.channels' = []", "has 0 elements", "at least 1"}},
      {"train: {crop: [1, 2]}", {"'train.crop' = [1, 2]", "has 2 elements", "exactly 3"}},
      {"train: {lr_steps: [0.5, 2]}", {"'train.lr_steps'", "element 1, 2.0", "[0, 1]"}},
  };
  for (const auto& c : cases) {
    const std::string f = d.write("t.yaml", c.yaml + "\n");
    std::vector<std::string> parts = c.parts;
    parts.push_back(f);
    expect_mentions(error_of([&] { load_config(f, test_schema()); }), parts);
  }
  expect_mentions(error_of([&] { load_config(d.write("e.yaml", ""), {"model.depth=100"}, test_schema()); }),
                  {"command-line override 'model.depth=100'", "= 100", "[1, 16]"});
}

TEST(ConfigErrors, MissingAndUnparsableFiles) {
  TempDir d;
  const std::string missing = d.path("nope.yaml");
  expect_mentions(error_of([&] { load_config(missing, test_schema()); }), {missing, "does not exist"});

  const std::string child = d.write("child.yaml", "_base_: gone.yaml\n");
  expect_mentions(error_of([&] { load_config(child, test_schema()); }),
                  {d.path("gone.yaml"), "does not exist", child});

  const std::string bad = d.write("bad.yaml", "model:\n  depth: 3\n  kind: [unclosed\n");
  expect_mentions(error_of([&] { load_config(bad, test_schema()); }), {bad, "cannot parse", "line "});
  const std::string bad_child = d.write("badchild.yaml", "_base_: bad.yaml\n");
  expect_mentions(error_of([&] { load_config(bad_child, test_schema()); }), {bad, "cannot parse", bad_child});

  expect_mentions(error_of([&] { load_config(d.write("bb.yaml", "_base_: {a: 1}\n"), test_schema()); }),
                  {"_base_ must be a file path"});
  fs::create_directories(d.path("adir"));
  expect_mentions(error_of([&] { load_config(d.path("adir"), test_schema()); }), {d.path("adir"), "not a regular file"});
}

TEST(ConfigErrors, BaseCycleShowsTheChain) {
  TempDir d;
  d.write("a.yaml", "_base_: b.yaml\n");
  d.write("b.yaml", "_base_: sub/../c.yaml\n");
  d.write("c.yaml", "_base_: a.yaml\n");
  expect_mentions(error_of([&] { load_config(d.path("a.yaml"), test_schema()); }),
                  {"cycle", d.path("a.yaml") + " -> " + d.path("b.yaml") + " -> " + d.path("c.yaml") + " -> " +
                                d.path("a.yaml")});
  d.write("self.yaml", "_base_: [self.yaml]\n");
  expect_mentions(error_of([&] { load_config(d.path("self.yaml"), test_schema()); }),
                  {"cycle", d.path("self.yaml") + " -> " + d.path("self.yaml")});
}

TEST(ConfigErrors, CrossKeyCheck) {
  TempDir d;
  const std::string f = d.write("c.yaml", "data: {augment: {scale_min: 1.2}}\n");
  expect_mentions(error_of([&] { load_config(f, rafare_schema()); }),
                  {f, "data.augment.scale_min = 1.2", "data.augment.scale_max = 1.1"});
  // Fixed by an override.
  EXPECT_DOUBLE_EQ(load_config(f, {"data.augment.scale_max=1.5"}, rafare_schema()).get_float("data.augment.scale_max"),
                   1.5);
}

// ---- the schema itself.

TEST(Schema, DeclarationMistakesAreRejected) {
  Schema s;
  s.add_int("a.b", 1, "doc");
  expect_mentions(error_of([&] { s.add_int("a.b", 1, "doc"); }), {"'a.b'", "twice"});
  expect_mentions(error_of([&] { s.add_int("a", 1, "doc"); }), {"'a'", "section"});
  expect_mentions(error_of([&] { s.add_int("a.b.c", 1, "doc"); }), {"'a.b.c'", "'a.b'"});
  expect_mentions(error_of([&] { s.add_int("Bad-Path", 1, "doc"); }), {"'Bad-Path'", "malformed"});
  expect_mentions(error_of([&] { s.add_int("x.y", 0, "doc", Range::at_least(1)); }), {"'x.y'", "= 0", ">= 1"});
  expect_mentions(error_of([&] { s.add_string("x.k", "z", "doc", {"a", "b"}); }), {"'x.k'", "not one of: a, b"});
  EXPECT_FALSE(s.has_key("x.y"));  // a rejected key is not declared
}

TEST(Schema, MarkdownTableListsEveryKeyWithTypeAndDefault) {
  const Schema schema = test_schema();
  const std::string t = schema.markdown_table();
  for (const auto& k : schema.keys()) {
    expect_mentions(t, {"`" + k.path + "`", k.doc});
  }
  expect_mentions(t, {"| list of int |", "`[8, 16]`", "one of: resnet, vit, mlp", "exactly 3 elements"});
}

TEST(RafareSchema, DefaultsAreValidAndDeviceFormIsChecked) {
  const Config c = Config::defaults(rafare_schema());
  EXPECT_EQ(c.get_int("runtime.threads"), 0);
  EXPECT_EQ(c.get_string("runtime.device"), "cpu");
  EXPECT_FALSE(c.get_bool("runtime.deterministic"));
  EXPECT_EQ(c.get_int("data.resolution"), 512);
  EXPECT_EQ(c.get_int("data.points_per_item"), 5000);
  EXPECT_DOUBLE_EQ(c.get_float("data.augment.flip_prob"), 0.5);

  TempDir d;
  const std::string f = d.write("e.yaml", "");
  for (const std::string ok : {"cpu", "cuda", "cuda:0", "cuda:12"})
    EXPECT_EQ(load_config(f, {"runtime.device=" + ok}, rafare_schema()).get_string("runtime.device"), ok);
  for (const std::string bad : {"gpu", "cuda:", "cuda:x", "CUDA", "cuda:1 "})
    expect_mentions(error_of([&] { load_config(f, {"runtime.device=\"" + bad + "\""}, rafare_schema()); }),
                    {"'runtime.device' = \"" + bad + "\"", "cpu, cuda or cuda:N"});
  expect_mentions(error_of([&] { load_config(f, {"data.points_per_itme=3"}, rafare_schema()); }),
                  {"did you mean 'data.points_per_item'?"});
  expect_mentions(error_of([&] { load_config(f, {"data.resolution=8"}, rafare_schema()); }), {"= 8", ">= 16"});
}

TEST(RafareSchema, EmbeddedDataConfigSpellsOutEveryDataDefault) {
  const std::string f = std::string(RAFARE_SOURCE_DIR) + "/configs/data/embedded.yaml";
  const Config c = load_config(f, rafare_schema());
  EXPECT_TRUE(c == Config::defaults(rafare_schema()));
  for (const auto& key : c.keys())
    if (key.rfind("data.", 0) == 0) EXPECT_EQ(c.origin(key), f) << key << " is not set in " << f;

  TempDir d;
  const std::string child = d.write("exp.yaml", "_base_: " + f + "\ndata: {resolution: 256}\n");
  const Config e = load_config(child, rafare_schema());
  EXPECT_EQ(e.get_int("data.resolution"), 256);
  EXPECT_EQ(e.get_string("data.root"), "datasets/embedded");
  EXPECT_EQ(e.name(), "exp");
}
