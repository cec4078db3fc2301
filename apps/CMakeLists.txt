# The driver: build/bin/recon (run, status, eval, ...).
add_executable(recon recon/main.cc)
target_link_libraries(recon PRIVATE ${RECON_ALL_STAGE_LIBS} recon_driver recon_eval CLI11::CLI11)
target_compile_options(recon PRIVATE ${RECON_WARNINGS})
