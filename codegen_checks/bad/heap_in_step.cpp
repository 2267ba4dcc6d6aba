// Deliberately bad input: a control-path step that allocates, which stack_check.sh --forbid
// (the heap) must reject even when the step is otherwise bounded. The block escapes into a
// global so that the compiler cannot elide the allocation.
namespace ebike::fixed {
int* g_last = nullptr;
struct Bad {
  static int step(int x);
};
int Bad::step(int x) {
  delete g_last;
  g_last = new int(x);
  return *g_last + 1;
}
}  // namespace ebike::fixed
