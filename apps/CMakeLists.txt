# The command-line front doors: apps/cli (argument parsing over pipeline/driver), the driver
# `recon`, and one executable per row of the stage table, generated from apps/cli/stage_main.cc.in.
file(GLOB cli_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cc)
add_library(recon_cli STATIC ${cli_srcs})
target_link_libraries(recon_cli PUBLIC recon_driver recon_eval CLI11::CLI11)
target_compile_options(recon_cli PRIVATE ${RECON_WARNINGS})
# `recon help artifacts` prints README.md's "What comes out" section (apps/cli/help.cc), so the
# list of artifacts is written once.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/README.md)
file(READ ${CMAKE_SOURCE_DIR}/README.md readme)
string(FIND "${readme}" "## What comes out\n" artifacts_begin)
string(FIND "${readme}" "### Runs that go wrong" artifacts_end)
if(artifacts_begin LESS 0 OR artifacts_end LESS artifacts_begin)
  message(FATAL_ERROR "README.md: no '## What comes out' section before '### Runs that go wrong' (recon help artifacts)")
endif()
math(EXPR artifacts_begin "${artifacts_begin} + 18")
math(EXPR artifacts_len "${artifacts_end} - ${artifacts_begin}")
string(SUBSTRING "${readme}" ${artifacts_begin} ${artifacts_len} artifacts)
string(REPLACE "```\n" "" artifacts "${artifacts}")
file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/help/help_artifacts.inc
     CONTENT "R\"recon_readme(${artifacts})recon_readme\"\n" @ONLY)
target_include_directories(recon_cli PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/help)

add_executable(recon recon/main.cc)
target_link_libraries(recon PRIVATE recon_cli)
target_compile_options(recon PRIVATE ${RECON_WARNINGS})
# cmake --install BUILD --prefix PREFIX: the executables in PREFIX/bin, the job files and defaults
# in PREFIX/share/rgbd-recon/config (tests/e2e/install_test.cc).
install(TARGETS recon RUNTIME DESTINATION bin)
install(DIRECTORY ${CMAKE_SOURCE_DIR}/config/ DESTINATION share/rgbd-recon/config)
# The man page and the bash completion, generated from the built recon (apps/cli/help.h) so they
# describe exactly its command line, and installed where man and bash-completion look.
set(recon_docs ${CMAKE_BINARY_DIR}/share/man/man1/recon.1 ${CMAKE_BINARY_DIR}/share/bash-completion/completions/recon)
add_custom_command(OUTPUT ${recon_docs}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/share/man/man1
          ${CMAKE_BINARY_DIR}/share/bash-completion/completions
  COMMAND sh -c "$<TARGET_FILE:recon> help --man > ${CMAKE_BINARY_DIR}/share/man/man1/recon.1"
  COMMAND sh -c "$<TARGET_FILE:recon> completion bash > ${CMAKE_BINARY_DIR}/share/bash-completion/completions/recon"
  DEPENDS recon VERBATIM)
add_custom_target(recon_docs ALL DEPENDS ${recon_docs})
install(FILES ${CMAKE_BINARY_DIR}/share/man/man1/recon.1 DESTINATION share/man/man1)
install(FILES ${CMAKE_BINARY_DIR}/share/bash-completion/completions/recon DESTINATION share/bash-completion/completions)

recon_stage_table()
foreach(id name binary IN ZIP_LISTS RECON_STAGE_IDS RECON_STAGE_NAMES RECON_STAGE_BINARIES)
  set(STAGE_ID ${id})
  set(STAGE_NAME ${name})
  set(STAGE_BINARY ${binary})
  configure_file(cli/stage_main.cc.in ${CMAKE_CURRENT_BINARY_DIR}/stage_mains/${name}_main.cc @ONLY)
  add_executable(${binary} ${CMAKE_CURRENT_BINARY_DIR}/stage_mains/${name}_main.cc)
  target_link_libraries(${binary} PRIVATE recon_cli)
  target_compile_options(${binary} PRIVATE ${RECON_WARNINGS})
  install(TARGETS ${binary} RUNTIME DESTINATION bin)
endforeach()
