// Deliberately bad input: a control-path step calling a project function whose translation
// unit the call graph was not given, so that its stack and its callees (the heap?) are
// unknown: stack_check.sh --open --must-define '^_ZN5ebike' must reject it.
namespace ebike::fixed {
int elsewhere(int x);
struct Bad {
  static int step(int x);
};
int Bad::step(int x) { return 2 * elsewhere(x) + 1; }
}  // namespace ebike::fixed
