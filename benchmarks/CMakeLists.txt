# Benchmark programs; tools/bench.sh runs them beside their references and
# README.md records the numbers.
file(GLOB bench_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(src ${bench_srcs})
  get_filename_component(name ${src} NAME_WE)
  rafare_program(${name} SOURCES ${src} LIBS rafare_dataset)
endforeach()
