rafare_layer(rafare_core core yaml-cpp nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)

rafare_layer(rafare_geometry geometry rafare_core Eigen3::Eigen tinyobjloader::tinyobjloader)
rafare_layer(rafare_render render rafare_geometry ${OpenCV_LIBS})
target_include_directories(rafare_render SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
rafare_layer(rafare_face face rafare_render)
rafare_layer(rafare_dataset dataset rafare_face)

set(cli_libs rafare_dataset)
if(RAFARE_WITH_TORCH)
  rafare_layer(rafare_data data rafare_dataset ${TORCH_LIBRARIES})
  target_precompile_headers(rafare_data PRIVATE ${PROJECT_SOURCE_DIR}/rafare/core/torch_pch.h)
  list(APPEND cli_libs rafare_data)
endif()

file(GLOB cli_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
rafare_program(rafare SOURCES ${cli_srcs} LIBS ${cli_libs} CLI11::CLI11)
