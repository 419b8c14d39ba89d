# Native build: the portable libraries as a host shared library (loaded by the
# Python tools) and every GoogleTest suite under test/test_*/ (one executable
# per folder, the layout PlatformIO's `native` env uses too).
cmake_minimum_required(VERSION 3.16)
project(ironfit C CXX)

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_CXX_STANDARD 14)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

# Warnings are errors; no FMA contraction, so float32 results are the ones
# the AVR computes up to libm rounding.
set(IFIT_WARN -Wall -Wextra -Werror -ffp-contract=off)

# The core, as the shared library the Python tools load with ctypes.
file(GLOB IFIT_CORE_SRC CONFIGURE_DEPENDS lib/ironfit/src/*.c)
add_library(ironfit SHARED ${IFIT_CORE_SRC})
target_include_directories(ironfit PUBLIC lib/ironfit/src)
target_compile_options(ironfit PRIVATE ${IFIT_WARN})
target_link_libraries(ironfit PRIVATE m)

# The same core as the Mega builds it: with the noise-bias correction
# (IFIT_ALS, ironfit.h) and the outlier gate's ellipsoid anchor
# (IFIT_ENG_ELLIPSOID_GATE): the host tools' float32 ALS and the Mega's
# engine (core.library(als=True)).
add_library(ironfit_als SHARED ${IFIT_CORE_SRC})
target_include_directories(ironfit_als PUBLIC lib/ironfit/src)
target_compile_options(ironfit_als PRIVATE ${IFIT_WARN})
target_compile_definitions(ironfit_als PRIVATE IFIT_ALS=1 IFIT_ENG_ELLIPSOID_GATE=1)
target_link_libraries(ironfit_als PRIVATE m)

# The calibration core computes in float only (on AVR double is float, and
# the host must compute the same thing): any promotion to double is an error.
set(IFIT_CORE_MODULES ifit_cov ifit_fit ifit_i96 ifit_linalg ifit_moments ifit_quadric ifit_solve ifit_status)
foreach(m ${IFIT_CORE_MODULES})  # (for every target that builds them)
  set_source_files_properties(lib/ironfit/src/${m}.c PROPERTIES COMPILE_OPTIONS "-Wdouble-promotion;-Wfloat-conversion")
endforeach()

# Every portable library under lib/, for the tests, with sanitizers so a bad
# input that would crash or read out of bounds fails the test.
option(IFIT_SANITIZE "build tests with ASan and UBSan" ON)
set(IFIT_SAN "")
if(IFIT_SANITIZE)
  set(IFIT_SAN -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
endif()
file(GLOB IFIT_LIB_SRC CONFIGURE_DEPENDS lib/*/src/*.c lib/*/src/*.cpp)
file(GLOB IFIT_LIB_DIRS LIST_DIRECTORIES true CONFIGURE_DEPENDS lib/*/src)
add_library(ifit_libs STATIC ${IFIT_LIB_SRC})
target_include_directories(ifit_libs PUBLIC ${IFIT_LIB_DIRS})
target_compile_options(ifit_libs PRIVATE ${IFIT_WARN} ${IFIT_SAN})
target_link_options(ifit_libs PUBLIC ${IFIT_SAN})
target_link_libraries(ifit_libs PUBLIC m)
# the core as the Mega builds it (IFIT_ALS, the ellipsoid anchor), for
# test/test_als and test_engine_als
add_library(ifit_core_als STATIC ${IFIT_CORE_SRC})
target_include_directories(ifit_core_als PUBLIC lib/ironfit/src)
target_compile_options(ifit_core_als PRIVATE ${IFIT_WARN} ${IFIT_SAN})
target_compile_definitions(ifit_core_als PUBLIC IFIT_ALS=1 IFIT_ENG_ELLIPSOID_GATE=1)
target_link_options(ifit_core_als PUBLIC ${IFIT_SAN})
target_link_libraries(ifit_core_als PUBLIC m)

find_package(GTest REQUIRED)
enable_testing()
file(GLOB IFIT_SUITES LIST_DIRECTORIES true CONFIGURE_DEPENDS test/test_*)
foreach(dir ${IFIT_SUITES})
  if(IS_DIRECTORY ${dir})
    get_filename_component(suite ${dir} NAME)
    file(GLOB suite_src CONFIGURE_DEPENDS ${dir}/*.cpp ${dir}/*.c)
    if(NOT suite_src)
      # a suite folder someone has only just created: nothing to build yet
      message(STATUS "skipping ${suite}: no sources")
      continue()
    endif()
    add_executable(${suite} ${suite_src})
    target_include_directories(${suite} PRIVATE test)
    target_compile_options(${suite} PRIVATE ${IFIT_WARN} ${IFIT_SAN})
    if(suite STREQUAL "test_als")
      target_link_libraries(${suite} PRIVATE ifit_core_als GTest::gtest)
    else()
      target_link_libraries(${suite} PRIVATE ifit_libs GTest::gtest)
    endif()
    add_test(NAME ${suite} COMMAND ${suite} WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
    if(suite STREQUAL "test_engine")
      # the engine again as the Mega builds it, with the outlier gate's ellipsoid
      # anchor (IFIT_ENG_ELLIPSOID_GATE, ifit_engine.h): the same intake rules hold
      add_executable(test_engine_als ${suite_src})
      target_include_directories(test_engine_als PRIVATE test ${IFIT_LIB_DIRS})
      target_compile_options(test_engine_als PRIVATE ${IFIT_WARN} ${IFIT_SAN})
      target_link_libraries(test_engine_als PRIVATE ifit_core_als GTest::gtest)
      add_test(NAME test_engine_als COMMAND test_engine_als WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
    endif()
  endif()
endforeach()
