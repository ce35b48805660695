# The `train` program: configs -> RafareTrainer (rafare/engine).
rafare_program(train SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp LIBS rafare_engine CLI11::CLI11)
target_precompile_headers(train REUSE_FROM rafare_nn)
