find_package(GTest REQUIRED)
include(GoogleTest)

# One test program per test file, named after it (tests/geometry/test_x.cpp ->
# test_geometry_x), so one broken file never blocks the others' builds.
function(rafare_tests layer libs)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${layer}/test_*.cpp)
  foreach(src ${srcs})
    get_filename_component(stem ${src} NAME_WE)
    string(REPLACE "test_" "" stem ${stem})
    set(name test_${layer}_${stem})
    rafare_program(${name} SOURCES ${src} LIBS ${libs} GTest::gtest GTest::gtest_main)
    target_compile_definitions(${name} PRIVATE
      RAFARE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" RAFARE_BINARY_DIR="${PROJECT_BINARY_DIR}")
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
      PROPERTIES ENVIRONMENT "RAFARE_BIN=${PROJECT_BINARY_DIR}/bin")
    if(layer STREQUAL "cli")
      add_dependencies(${name} rafare)
    endif()
  endforeach()
endfunction()

rafare_tests(core rafare_core)
rafare_tests(geometry rafare_geometry)
rafare_tests(render rafare_render)
rafare_tests(face rafare_face)
rafare_tests(dataset rafare_dataset)
rafare_tests(benchmark rafare_benchmark)
rafare_tests(report rafare_report)
rafare_tests(synth rafare_synth)
rafare_tests(video "rafare_video;rafare_dataset")
# The programs' own objects (rafare/program); not in sanitizer builds, which
# leave out the operator new they test.
if(NOT RAFARE_SANITIZE)
  rafare_tests(program "")
endif()
# tests/cli runs the built `rafare` program.
rafare_tests(cli "rafare_benchmark;rafare_video")
if(RAFARE_WITH_TORCH)
  rafare_tests(data rafare_data)
  rafare_tests(nn rafare_nn)
  rafare_tests(models rafare_models)
  rafare_tests(engine rafare_engine)
  rafare_tests(eval rafare_eval)
  rafare_tests(dist rafare_engine)
  add_dependencies(test_dist_distributed_training train)  # runs the built `train`
  # tests/train runs the `train` program (train/main.cpp) as a user does.
  rafare_tests(train rafare_dataset)
  add_dependencies(test_train_train_program train)
  add_dependencies(test_eval_reconstructor rafare)  # runs the built `rafare reconstruct`
  add_dependencies(test_eval_video_reconstruction rafare)  # runs the built `rafare train-synth`
endif()

# tools/chaos_train.sh with 3 kills (a step, a checkpoint write, a validation)
# on its small staged run: the weights after the resumes are the uninterrupted
# run's, bit for bit. The full 20-kill figure is in docs/reliability.md.
if(RAFARE_WITH_TORCH)
  add_test(NAME chaos_train.three_kills
           COMMAND ${PROJECT_SOURCE_DIR}/tools/chaos_train.sh --kills 3 --bin ${PROJECT_BINARY_DIR}/bin)
  set_tests_properties(chaos_train.three_kills PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)
endif()

# report.html of `rafare evaluate` in headless Chromium (tests/report): rows,
# sorting, a 3D viewer that draws, no console error.
if(NOT RAFARE_SANITIZE)
  add_test(NAME report.browser COMMAND ${PROJECT_SOURCE_DIR}/tests/report/browser_report.sh ${PROJECT_BINARY_DIR}/bin)
  set_tests_properties(report.browser PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()

# The malformed-input corpus (tests/corpus/malformed_inputs.sh): every file
# kind a command reads, broken, and bad options; each a clean refusal.
# tools/sanitize.sh runs it against the sanitizer build instead.
if(NOT RAFARE_SANITIZE)
  add_test(NAME corpus.malformed_inputs
           COMMAND ${PROJECT_SOURCE_DIR}/tests/corpus/malformed_inputs.sh ${PROJECT_BINARY_DIR}/bin)
  set_tests_properties(corpus.malformed_inputs PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900
                       ENVIRONMENT "RAFARE_CORPUS_CASES=91")
endif()

# tools/ratio_spread.py (how a dataset's CD ratio moves with
# its draw of images) on results.csv files with known answers.
if(NOT RAFARE_SANITIZE)
  add_test(NAME tools.ratio_spread COMMAND ${PROJECT_SOURCE_DIR}/tests/tools/ratio_spread.sh)
  set_tests_properties(tools.ratio_spread PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)
endif()
