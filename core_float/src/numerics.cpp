#include "ebike/float/numerics.hpp"
