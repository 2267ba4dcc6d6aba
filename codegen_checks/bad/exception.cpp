// Deliberately bad input: a throw, which references the C++ exception runtime (__cxa_throw,
// __cxa_allocate_exception): not an allowed helper, extern_check.sh must reject it.
int checked(int x) {
  if (x < 0) throw x;
  return x;
}
