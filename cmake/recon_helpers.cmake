# Helpers: one per kind of target (DESIGN.md convention 10).

set(RECON_WARNINGS -Wall -Wextra -Wno-unused-parameter)

# recon_module(NAME DEPS ...): library recon_NAME from pipeline/NAME/*.cc (header-only if none).
function(recon_module name)
  cmake_parse_arguments(M "" "" "DEPS" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/pipeline/${name}/*.cc)
  if(srcs)
    add_library(recon_${name} STATIC ${srcs})
    target_include_directories(recon_${name} PUBLIC ${CMAKE_SOURCE_DIR})
    target_link_libraries(recon_${name} PUBLIC ${M_DEPS} OpenMP::OpenMP_CXX)
    target_compile_options(recon_${name} PRIVATE ${RECON_WARNINGS})
    target_compile_definitions(recon_${name} PUBLIC RECON_VERSION="${PROJECT_VERSION}")
  else()
    add_library(recon_${name} INTERFACE)
    target_include_directories(recon_${name} INTERFACE ${CMAKE_SOURCE_DIR})
    target_link_libraries(recon_${name} INTERFACE ${M_DEPS} OpenMP::OpenMP_CXX)
  endif()
endfunction()

# recon_stage_table(): the stage table (pipeline/stage/stage_table.h, its X(...) rows) as three
# lists in the caller's scope, in run order: RECON_STAGE_IDS (kExtractFrames, ...),
# RECON_STAGE_NAMES (extract_frames, ...) and RECON_STAGE_BINARIES (recon-extract-frames, ...).
function(recon_stage_table)
  set(table ${CMAKE_SOURCE_DIR}/pipeline/stage/stage_table.h)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${table})
  file(READ ${table} text)
  string(REGEX MATCHALL "\n *X\\([^)]*\\)" rows "${text}")
  set(ids)
  set(names)
  set(binaries)
  foreach(row ${rows})
    if(NOT row MATCHES "X\\(([A-Za-z]+), *([a-z_]+), *\"([^\"]+)\", *\"([^\"]+)\"\\)")
      message(FATAL_ERROR "${table}: cannot read the row '${row}'")
    endif()
    list(APPEND ids ${CMAKE_MATCH_1})
    list(APPEND names ${CMAKE_MATCH_2})
    list(APPEND binaries ${CMAKE_MATCH_4})
  endforeach()
  set(RECON_STAGE_IDS ${ids} PARENT_SCOPE)
  set(RECON_STAGE_NAMES ${names} PARENT_SCOPE)
  set(RECON_STAGE_BINARIES ${binaries} PARENT_SCOPE)
endfunction()

# recon_stage(NAME DEPS ...): library recon_stage_NAME from stages/NAME/*.cc, on the stage
# framework (recon_stage). Its executable is generated from the table (apps/CMakeLists.txt).
function(recon_stage name)
  cmake_parse_arguments(S "" "" "DEPS" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/stages/${name}/*.cc)
  if(NOT srcs)
    message(FATAL_ERROR "stage ${name} of pipeline/stage/stage_table.h has no stages/${name}/*.cc")
  endif()
  add_library(recon_stage_${name} STATIC ${srcs})
  target_include_directories(recon_stage_${name} PUBLIC ${CMAKE_SOURCE_DIR})
  target_link_libraries(recon_stage_${name} PUBLIC recon_stage ${S_DEPS})
  target_compile_options(recon_stage_${name} PRIVATE ${RECON_WARNINGS})
endfunction()

# recon_test(FILE DEPS ...): one gtest executable per test file, registered with ctest.
function(recon_test file)
  cmake_parse_arguments(T "" "" "DEPS;LABELS" ${ARGN})
  get_filename_component(tname ${file} NAME_WE)
  add_executable(${tname} ${file})
  target_link_libraries(${tname} PRIVATE ${T_DEPS} recon_test_support GTest::gtest GTest::gtest_main)
  target_compile_options(${tname} PRIVATE ${RECON_WARNINGS})
  target_compile_definitions(${tname} PRIVATE
    RECON_SHARED_DATA="${RECON_SHARED_DIR}/data"
    RECON_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    RECON_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
  gtest_discover_tests(${tname} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "${T_LABELS}")
endfunction()

# recon_private_isa(TARGET ARCH SOURCES...): builds SOURCES (files of TARGET, a library or an executable)
# with ARCH (another -march than the rest) and adds them back to TARGET as one relocatable object in which
# only their strong definitions (our functions) stay global. Their weak copies of inline and template code
# (Eigen, PCL, std) become local and leave their COMDAT groups, so the linker can never keep one ISA's copy
# of a template for the callers built for the other ISA (Eigen's packet sizes and buffers differ between
# them). The partial link is cmake/private_isa_object.cmake; tests/reliability/isa_symbols_check.py checks it.
function(recon_private_isa target arch)
  set(abs)
  foreach(s ${ARGN})
    list(APPEND abs ${CMAKE_SOURCE_DIR}/${s})
  endforeach()
  get_target_property(srcs ${target} SOURCES)
  set(kept)
  foreach(s ${srcs})
    get_filename_component(a ${s} ABSOLUTE BASE_DIR ${CMAKE_CURRENT_SOURCE_DIR})
    if(NOT a IN_LIST abs)
      list(APPEND kept ${s})
    endif()
  endforeach()
  set_property(TARGET ${target} PROPERTY SOURCES ${kept})
  set_property(TARGET ${target} PROPERTY LINKER_LANGUAGE CXX)
  set(obj ${target}_private_isa)
  add_library(${obj} OBJECT ${abs})
  # The same compile settings as TARGET (its own and its dependencies'), then ARCH after the global -march.
  get_target_property(deps ${target} LINK_LIBRARIES)
  if(deps)
    target_link_libraries(${obj} PRIVATE ${deps})
  endif()
  target_include_directories(${obj} PRIVATE $<TARGET_PROPERTY:${target},INCLUDE_DIRECTORIES>)
  if(RECON_WITH_PCL)
    target_include_directories(${obj} SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
  endif()
  target_compile_definitions(${obj} PRIVATE $<TARGET_PROPERTY:${target},COMPILE_DEFINITIONS>)
  target_compile_options(${obj} PRIVATE $<TARGET_PROPERTY:${target},COMPILE_OPTIONS> ${arch})
  set(out ${CMAKE_CURRENT_BINARY_DIR}/${obj}.o)
  add_custom_command(OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -DOUT=${out} -DLD=${CMAKE_LINKER} -DNM=${CMAKE_NM} -DOBJCOPY=${CMAKE_OBJCOPY}
            "-DOBJECTS=$<TARGET_OBJECTS:${obj}>" -P ${CMAKE_SOURCE_DIR}/cmake/private_isa_object.cmake
    DEPENDS $<TARGET_OBJECTS:${obj}> ${CMAKE_SOURCE_DIR}/cmake/private_isa_object.cmake
    COMMENT "Partial link of ${obj} (${arch}), its weak definitions made local"
    VERBATIM)
  set_source_files_properties(${out} PROPERTIES EXTERNAL_OBJECT TRUE GENERATED TRUE)
  target_sources(${target} PRIVATE ${out})
  add_dependencies(${target} ${obj})
endfunction()
