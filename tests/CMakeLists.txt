find_package(GTest REQUIRED)
find_package(NLopt REQUIRED)  # SLSQP: an independent constrained optimum in the solver's tests
include(GoogleTest)

# Every tests/<layer>/*_test.cpp joins one test binary; each TEST is its own CTest test.
file(GLOB_RECURSE JOINTLIMITS_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
add_executable(jointlimits_tests ${JOINTLIMITS_TEST_SOURCES})
target_include_directories(jointlimits_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(jointlimits_tests PRIVATE jointlimits GTest::gtest GTest::gtest_main GTest::gmock
                      nlohmann_json::nlohmann_json NLopt::nlopt)
target_compile_options(jointlimits_tests PRIVATE -Wall -Wextra)
target_compile_definitions(jointlimits_tests PRIVATE
  JOINTLIMITS_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  JOINTLIMITS_CLI="$<$<TARGET_EXISTS:jointlimits_cli>:$<TARGET_FILE:jointlimits_cli>>")
gtest_discover_tests(jointlimits_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)

# Install test: installs this build tree into a scratch prefix, then configures, builds and runs
# tests/install/consumer against it with find_package(jointlimits). The fixture test first
# brings the installed targets up to date, so the install never picks up a stale or partial build.
set(JOINTLIMITS_INSTALL_TEST_TARGETS jointlimits)
if(TARGET jointlimits_cli)
  list(APPEND JOINTLIMITS_INSTALL_TEST_TARGETS jointlimits_cli)
endif()
add_test(NAME install.build
         COMMAND ${CMAKE_COMMAND} --build ${PROJECT_BINARY_DIR} --config $<CONFIG>
                 --target ${JOINTLIMITS_INSTALL_TEST_TARGETS})
add_test(NAME install.find_package
         COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR}
                 -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/install/consumer
                 -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install_test -DCONFIG=$<CONFIG>
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/install/run_install_test.cmake)
set_tests_properties(install.build PROPERTIES TIMEOUT 300 FIXTURES_SETUP jointlimits_install_build)
set_tests_properties(install.find_package PROPERTIES TIMEOUT 300 FIXTURES_REQUIRED jointlimits_install_build
                     RUN_SERIAL TRUE)
