# Helpers shared by every CMakeLists of the project.

# rafare_layer(NAME DIR DEPS...): a static library of every .cpp in DIR.
# Layers point one way: core <- geometry <- render <- face <- dataset <- data (torch).
function(rafare_layer name dir)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*.cpp)
  add_library(${name} STATIC ${srcs})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PUBLIC ${ARGN})
  target_compile_options(${name} PRIVATE -Wall -Wextra -Wno-unused-parameter)
endfunction()

# rafare_program(NAME SOURCES... LIBS ...): every program links jemalloc (see
# rafare/program/allocator_conf.cpp for why), the allocator settings object and
# an operator new whose failure names its size (rafare/program/operator_new.cpp).
function(rafare_program name)
  cmake_parse_arguments(P "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${P_SOURCES} ${PROJECT_SOURCE_DIR}/rafare/program/allocator_conf.cpp)
  if(RAFARE_SANITIZE)
    target_link_libraries(${name} PRIVATE ${P_LIBS})
  else()
    # operator new that names the size of a failed allocation (ASan has its own).
    target_sources(${name} PRIVATE ${PROJECT_SOURCE_DIR}/rafare/program/operator_new.cpp)
    target_link_libraries(${name} PRIVATE ${P_LIBS} ${JEMALLOC_LIBRARY})
  endif()
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
endfunction()
