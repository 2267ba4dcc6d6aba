// Deliberately bad input: a frame sized at run time (alloca), reported "dynamic" by
// -fstack-usage, which stack_check.sh must reject.
#include <alloca.h>
namespace ebike::fixed {
struct Bad {
  static int step(unsigned n);
};
int Bad::step(unsigned n) {
  auto* p = static_cast<volatile char*>(alloca(n + 1U));
  p[n] = 1;
  return p[n];
}
}  // namespace ebike::fixed
