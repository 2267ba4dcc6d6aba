// Deliberately bad input: an indirect call on the control path, whose callee (and stack) the
// call graph cannot know, which stack_check.sh must reject unless told --open.
namespace ebike::fixed {
struct Bad {
  static int step(int (*hook)(int), int x);
};
int Bad::step(int (*hook)(int), int x) { return 2 * hook(x) + 1; }
}  // namespace ebike::fixed
