#include "sphered/measure/conic_fit.hpp"
