// Deliberately bad input: a control-path step with a 4 KiB local buffer, far over the stack
// budget, which stack_check.sh must reject.
namespace ebike::fixed {
struct Bad {
  static int step(const int* in, unsigned n);
};
int Bad::step(const int* in, unsigned n) {
  volatile int buffer[1024];
  for (unsigned i = 0; i < 1024U; ++i) buffer[i] = in[i % n];
  int s = 0;
  for (unsigned i = 0; i < 1024U; ++i) s += buffer[i];
  return s;
}
}  // namespace ebike::fixed
