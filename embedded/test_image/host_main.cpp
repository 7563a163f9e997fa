// The host reference: the same steps as the image, written to stdout.
#include <cstdio>

#include "cases.hpp"

int main() {
  manreg_embedded::Hooks hooks;
  hooks.emit = [](const char* line) { std::fputs(line, stdout); };
  return manreg_embedded::run_cases(hooks);
}
