// Deliberately bad object: on aarch64, long double arithmetic calls libgcc's soft-float
// helpers (__multf3), which check_objects.sh must reject.
long double scale(long double a, long double b) { return a * b; }
