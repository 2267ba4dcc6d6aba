// Deliberately bad input: recursion on the control path (no static stack bound), which
// stack_check.sh must report as a cycle of the call graph. Two calls per level and noinline:
// -O2 can turn neither into a loop.
namespace ebike::fixed {
__attribute__((noinline)) int leaves(int n);
__attribute__((noinline)) int branch(int n) { return leaves(n - 1) + leaves(n - 2); }
int leaves(int n) { return n < 2 ? 1 : branch(n); }
struct Bad {
  static int step(int n);
};
int Bad::step(int n) { return leaves(n); }
}  // namespace ebike::fixed
