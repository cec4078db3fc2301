# The command-line front doors: apps/cli (argument parsing over pipeline/driver), the driver
# `recon`, and one executable per row of the stage table, generated from apps/cli/stage_main.cc.in.
file(GLOB cli_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cc)
add_library(recon_cli STATIC ${cli_srcs})
target_link_libraries(recon_cli PUBLIC recon_driver recon_eval CLI11::CLI11)
target_compile_options(recon_cli PRIVATE ${RECON_WARNINGS})

add_executable(recon recon/main.cc)
target_link_libraries(recon PRIVATE recon_cli)
target_compile_options(recon PRIVATE ${RECON_WARNINGS})

recon_stage_table()
foreach(id name binary IN ZIP_LISTS RECON_STAGE_IDS RECON_STAGE_NAMES RECON_STAGE_BINARIES)
  set(STAGE_ID ${id})
  set(STAGE_NAME ${name})
  set(STAGE_BINARY ${binary})
  configure_file(cli/stage_main.cc.in ${CMAKE_CURRENT_BINARY_DIR}/stage_mains/${name}_main.cc @ONLY)
  add_executable(${binary} ${CMAKE_CURRENT_BINARY_DIR}/stage_mains/${name}_main.cc)
  target_link_libraries(${binary} PRIVATE recon_cli)
  target_compile_options(${binary} PRIVATE ${RECON_WARNINGS})
endforeach()
