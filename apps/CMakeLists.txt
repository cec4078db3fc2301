# The driver: build/bin/recon (run, status, eval, ...).
add_executable(recon recon/main.cc)
target_link_libraries(recon PRIVATE recon_stage_registry CLI11::CLI11)
target_compile_options(recon PRIVATE ${RECON_WARNINGS})
