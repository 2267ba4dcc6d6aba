// Deliberately bad object: heap allocation.
#include <memory>
int* make() { return new int(3); }
