# libFuzzer targets (clang only): tools/fuzz-smoke builds and runs them. The library and these
# targets are compiled with -fsanitize=fuzzer-no-link,address,undefined by that script; each
# target links the fuzzer's main.
foreach(target fuzz_crazyswarm_csv fuzz_trajectory fuzz_projection fuzz_controller)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE manreg::core)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
