// Deliberately bad input: a variable-length array (a GNU extension in C++), which the stack
// check build refuses with -Werror=vla: its frame size would depend on the input.
int sum(int n) {
  int values[n];
  for (int i = 0; i < n; ++i) values[i] = i;
  int s = 0;
  for (int i = 0; i < n; ++i) s += values[i];
  return s;
}
