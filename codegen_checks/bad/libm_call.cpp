// Deliberately bad object: a libm call the compiler cannot fold.
#include <cmath>
float wave(float x) { return std::sin(x); }
