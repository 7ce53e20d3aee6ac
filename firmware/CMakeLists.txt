# Host build of the firmware's portable core: unit tests (doctest, sanitizers on) and the
# shared library that tentacle_driver's virtual_device loads with ctypes.
#   cmake -S firmware -B build/firmware && cmake --build build/firmware && ctest --test-dir build/firmware
cmake_minimum_required(VERSION 3.16)
project(tentacle_firmware_core LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

option(TENTACLE_TESTS "build the core's unit tests" ON)
option(TENTACLE_SANITIZE "build the unit tests with AddressSanitizer and UBSan" ON)

set(CORE_SOURCES core/src/protocol.cpp core/src/device.cpp core/src/odrive.cpp)
set(WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)

# The library for ctypes: no sanitizer runtime (it is loaded into a plain Python).
add_library(tentacle_fw_host SHARED ${CORE_SOURCES} core/src/host_api.cpp)
target_include_directories(tentacle_fw_host PRIVATE core/include)
target_compile_options(tentacle_fw_host PRIVATE ${WARNINGS})
set_target_properties(tentacle_fw_host PROPERTIES CXX_VISIBILITY_PRESET default)

if(TENTACLE_TESTS)
  find_path(DOCTEST_INCLUDE_DIR doctest/doctest.h)
  if(NOT DOCTEST_INCLUDE_DIR)
    message(FATAL_ERROR "doctest is missing (the firmware tests use it). On Debian: apt-get install doctest-dev")
  endif()
  enable_testing()
  add_library(tentacle_core_tested STATIC ${CORE_SOURCES})
  target_include_directories(tentacle_core_tested PUBLIC core/include)
  target_compile_options(tentacle_core_tested PRIVATE ${WARNINGS})
  set(SANITIZE_FLAGS "")
  if(TENTACLE_SANITIZE)
    set(SANITIZE_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
    target_compile_options(tentacle_core_tested PRIVATE ${SANITIZE_FLAGS})
    target_link_options(tentacle_core_tested PUBLIC ${SANITIZE_FLAGS})
  endif()
  foreach(name test_protocol test_golden test_device)
    add_executable(${name} test/${name}.cpp test/main.cpp)
    target_include_directories(${name} PRIVATE ${DOCTEST_INCLUDE_DIR})
    target_compile_options(${name} PRIVATE ${SANITIZE_FLAGS})
    target_link_libraries(${name} PRIVATE tentacle_core_tested)
    target_compile_definitions(${name} PRIVATE
      TENTACLE_GOLDEN_FRAMES="${CMAKE_CURRENT_SOURCE_DIR}/golden_frames.txt")
    add_test(NAME ${name} COMMAND ${name})
  endforeach()
endif()
