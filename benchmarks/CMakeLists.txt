# Benchmark programs; tools/bench.sh runs them beside their references and
# README.md records the numbers.
file(GLOB bench_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
# Benchmarks of the torch layers (built only with RAFARE_WITH_TORCH).
set(bench_torch bench_train_step bench_mlp_query bench_allreduce bench_precision bench_loader)
foreach(src ${bench_srcs})
  get_filename_component(name ${src} NAME_WE)
  if(name IN_LIST bench_torch)
    if(RAFARE_WITH_TORCH AND (name STREQUAL "bench_allreduce" OR name STREQUAL "bench_precision" OR
                               name STREQUAL "bench_loader"))
      rafare_program(${name} SOURCES ${src} LIBS rafare_engine)
    elseif(RAFARE_WITH_TORCH)
      rafare_program(${name} SOURCES ${src} LIBS rafare_models rafare_data)
    endif()
  else()
    rafare_program(${name} SOURCES ${src} LIBS rafare_dataset)
  endif()
endforeach()
